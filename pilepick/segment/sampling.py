"""RoI sampling that gives occluded objects a larger share of the positive RoIs (an option).

torchvision's sampler draws the positive RoIs (proposals with IoU >= ``roi_fg_iou`` to a
ground-truth box) uniformly at random, so an object's share of them grows with how many
proposals match it; heavily occluded objects match fewer and are seen less by the box
classifier. With ``SegmenterConfig.roi_occlusion_power = p`` each ground-truth instance ``g``
instead gets a share of the sampled positives proportional to

    w_g = max(v_g, MIN_VISIBLE_FRACTION) ** -p,

``v_g`` its true visible fraction ``|visible| / |amodal|`` (``p = 0``: every instance alike;
``p = 1``: inversely with its visible fraction). A positive RoI of instance ``g`` is drawn with
probability ``w_g / n_g`` (``n_g`` its number of positive proposals), without replacement, by
``torch.multinomial`` on the global torch RNG (seeded runs repeat). The number of positives and
negatives and the negatives' uniform draw are torchvision's.
"""

from __future__ import annotations

import torch
from torch import Tensor

from pilepick.segment.masks import OCCLUDED, VISIBLE

__all__ = ["MIN_VISIBLE_FRACTION", "instance_weights", "sample_rois"]

#: Visible fractions below this count as this in the weights (an entirely hidden object would
#: otherwise weigh infinitely).
MIN_VISIBLE_FRACTION = 0.05


def instance_weights(masks: Tensor, power: float) -> Tensor:
    """``(N, H, W)`` label maps (0 background, 1 visible, 2 occluded) -> ``(N,)`` float32 weights
    ``max(visible fraction, MIN_VISIBLE_FRACTION) ** -power`` (an empty amodal mask counts as
    entirely hidden)."""
    flat = masks.flatten(1)
    visible = (flat == VISIBLE).sum(1).float()
    amodal = visible + (flat == OCCLUDED).sum(1).float()
    fraction = visible / amodal.clamp(min=1.0)
    return fraction.clamp(min=MIN_VISIBLE_FRACTION).pow(-float(power))


def sample_rois(labels: Tensor, matched: Tensor, weights: Tensor, batch_size: int,
                positive_fraction: float) -> Tensor:
    """Indices of the RoIs to train on, in increasing order (as torchvision's sampler returns them).

    Args:
        labels: ``(P,)`` int64 class of each proposal's matched instance: > 0 positive, 0
            background, -1 ignored.
        matched: ``(P,)`` int64 index of each proposal's matched instance (read for positives).
        weights: ``(N,)`` float instance weights (:func:`instance_weights`).
        batch_size: RoIs per image.
        positive_fraction: at most this share of them positive.
    """
    positive = torch.where(labels >= 1)[0]
    negative = torch.where(labels == 0)[0]
    num_pos = min(positive.numel(), int(batch_size * positive_fraction))
    num_neg = min(negative.numel(), batch_size - num_pos)
    chosen_pos = positive[:0]
    if num_pos:
        owner = matched[positive]
        per_instance = torch.bincount(owner, minlength=len(weights)).float()
        draw = weights.float()[owner] / per_instance[owner]
        chosen_pos = positive[torch.multinomial(draw, num_pos, replacement=False)]
    chosen_neg = negative[torch.randperm(negative.numel(), device=negative.device)[:num_neg]]
    return torch.cat([chosen_pos, chosen_neg]).sort().values
