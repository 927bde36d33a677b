"""Build the segmenter a :class:`SegmenterConfig` describes: one place that knows every model class.

``variant`` ``"softmax"``, ``"softmax_x2"`` and ``"relook"`` are
:class:`~pilepick.segment.model.OcclusionMaskRCNN`; ``"maskrcnn"`` is the stock peer
:class:`~pilepick.segment.stock.StockMaskRCNN`. Both take ``images`` / ``targets`` and return
losses or detections in the same format, so the trainer, the weights file, the evaluation and
``LearnedPerception`` treat them alike.
"""

from __future__ import annotations

import torch
from torch import nn

from pilepick.core.checks import check_positive_int
from pilepick.segment.config import SegmenterConfig
from pilepick.segment.model import OcclusionMaskRCNN
from pilepick.segment.stock import STOCK_VARIANT, StockMaskRCNN

__all__ = ["SEGMENTER_TYPES", "build_segmenter", "segmenter_class", "set_occluded_bias", "set_test_proposals"]

#: Every model class a weights file may hold.
SEGMENTER_TYPES: tuple[type[nn.Module], ...] = (OcclusionMaskRCNN, StockMaskRCNN)


def segmenter_class(config: SegmenterConfig) -> type[nn.Module]:
    """The model class of ``config.variant``."""
    return StockMaskRCNN if config.variant == STOCK_VARIANT else OcclusionMaskRCNN


def build_segmenter(config: SegmenterConfig, seed: int | None = None) -> nn.Module:
    """A randomly initialised model of ``config``; with ``seed`` the weights depend on it alone
    (the global torch RNG is left as it was)."""
    cls = segmenter_class(config)
    if seed is None:
        return cls(config)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return cls(config)


def set_test_proposals(model: nn.Module, proposals: int) -> None:
    """Keep ``proposals`` RPN boxes an image after NMS at test time (the RoIs the box head scores;
    ``config.rpn_post_nms_test``), in place; ``model.config`` records the new value. A test-time
    setting: more proposals find more occluded objects and cost a res5 pass each."""
    check_positive_int("proposals", proposals)
    rpn = model.net.rpn if isinstance(model, StockMaskRCNN) else model.rpn
    # torchvision's RPN reads its counts from this dict and has no setter for them.
    rpn._post_nms_top_n["testing"] = proposals
    model.config = model.config.replace(rpn_post_nms_test=proposals)


def set_occluded_bias(model: nn.Module, bias: float) -> None:
    """Add ``bias`` to the occluded mask logit before each pixel's argmax at test time
    (``config.occluded_logit_bias``), in place; ``model.config`` records the new value. The boxes,
    classes and scores do not change; a bias > 0 makes the occluded masks larger. InvalidArgumentError
    for a non-finite bias, or a nonzero one on the ``maskrcnn`` peer (it has no occluded masks)."""
    model.config = model.config.replace(occluded_logit_bias=bias)

