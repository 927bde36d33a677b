"""Mask tensors of the 3-class (background / visible / occluded) mask heads.

Mask channel / label convention everywhere: 0 background, 1 visible, 2 occluded.

* :func:`instance_density_map`: the relook model's inter-instance connection.
* :func:`mask_targets`: GT label maps cropped to RoIs, resized to M x M.
* :func:`paste_mask_labels`: per-detection M x M logits -> full-image label maps.
* :func:`channel_argmax`: the 3-class argmax of both, faster than ``torch.argmax`` on the CPU.

Boxes are ``(x1, y1, x2, y2)`` float pixels of the image the boxes live in.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor
from torchvision.ops import roi_align

from pilepick.core.errors import InvalidArgumentError

__all__ = [
    "BACKGROUND",
    "NUM_MASK_CLASSES",
    "OCCLUDED",
    "VISIBLE",
    "box_cells",
    "channel_argmax",
    "instance_density_map",
    "label_maps",
    "mask_targets",
    "paste_mask_labels",
]

BACKGROUND, VISIBLE, OCCLUDED = 0, 1, 2
NUM_MASK_CLASSES = 3


def box_cells(boxes: Tensor, scale: float, height: int, width: int) -> Tensor:
    """Integer cell ranges covered by boxes on a grid of ``scale`` cells per pixel.

    A box covers every cell it touches: ``x0 = floor(x1 * scale)``, ``x1' = ceil(x2 *
    scale)`` (same for y), clipped to the grid and at least one cell wide and high.

    Args:
        boxes: ``(R, 4) float`` boxes in pixels.
        scale: cells per pixel (1/16 for the C4 feature map, 1 for the image).
        height, width: grid size in cells.

    Returns:
        ``(R, 4) int64`` half-open ``(x0, y0, x1, y1)`` cell ranges.
    """
    if boxes.ndim != 2 or boxes.shape[1] != 4:
        raise InvalidArgumentError(f"boxes must be (R, 4), got shape {tuple(boxes.shape)}")
    b = boxes.detach().to(torch.float64) * scale
    x0 = b[:, 0].floor().clamp(0, width - 1)
    y0 = b[:, 1].floor().clamp(0, height - 1)
    x1 = torch.maximum(b[:, 2].ceil().clamp(max=width), x0 + 1)
    y1 = torch.maximum(b[:, 3].ceil().clamp(max=height), y0 + 1)
    return torch.stack((x0, y0, x1, y1), dim=1).to(torch.int64)


@torch.no_grad()
def instance_density_map(
    probs: Tensor,
    boxes: Tensor,
    batch_index: Tensor,
    canvas_size: tuple[int, int, int],
    spatial_scale: float,
) -> Tensor:
    """Sum of every instance's mask probabilities, each resized to its box (relook).

    Each RoI's ``(3, M, M)`` probabilities are resized bilinearly (align_corners=False) to
    the cells its box covers at ``spatial_scale`` (:func:`box_cells`) and ADDED into a zero
    canvas of its image. No normalisation; the background channel is summed too (authors'
    code). No gradient flows through (the probabilities are treated as constants).

    Args:
        probs: ``(R, 3, M, M) float`` softmax probabilities (bg, visible, occluded).
        boxes: ``(R, 4) float`` boxes in input-image pixels.
        batch_index: ``(R,) int64`` image of each RoI, in ``[0, B)``.
        canvas_size: ``(B, h, w)``: images and feature-map cells.
        spatial_scale: cells per pixel (1/16 for C4).

    Returns:
        ``(B, 3, h, w)`` density map, dtype and device of ``probs``.
    """
    n_images, height, width = canvas_size
    if probs.ndim != 4 or probs.shape[0] != boxes.shape[0] or probs.shape[2] != probs.shape[3]:
        raise InvalidArgumentError(
            f"probs must be (R, C, M, M) with R = {boxes.shape[0]} boxes, got {tuple(probs.shape)}"
        )
    if batch_index.shape != (boxes.shape[0],):
        raise InvalidArgumentError(
            f"batch_index must be ({boxes.shape[0]},), got {tuple(batch_index.shape)}"
        )
    canvas = probs.new_zeros((n_images, probs.shape[1], height, width))
    cells = box_cells(boxes, spatial_scale, height, width).tolist()
    for k, (x0, y0, x1, y1) in enumerate(cells):
        resized = F.interpolate(probs[k : k + 1], size=(y1 - y0, x1 - x0), mode="bilinear",
                                align_corners=False)
        canvas[int(batch_index[k]), :, y0:y1, x0:x1] += resized[0]
    return canvas


def label_maps(visible: Tensor, occluded: Tensor) -> Tensor:
    """``(N, H, W)`` visible and occluded masks (bool/uint8) -> ``(N, H, W) uint8`` labels
    0 / 1 / 2. Raises if a pixel is both visible and occluded for one instance."""
    vis, occ = visible.bool(), occluded.bool()
    both = int((vis & occ).sum())
    if both:
        raise InvalidArgumentError(
            f"{both} pixels are both visible and occluded; expected disjoint masks per instance"
        )
    return vis.to(torch.uint8) * VISIBLE + occ.to(torch.uint8) * OCCLUDED


def mask_targets(labels: Tensor, boxes: Tensor, matched: Tensor, size: int) -> Tensor:
    """Training targets of the mask head, as in the authors' code.

    Each matched GT label map is one-hot encoded, cropped to the RoI and resized bilinearly
    to ``size x size`` (RoIAlign at scale 1), then argmax over the 3 channels.

    Args:
        labels: ``(N, H, W) uint8`` GT label maps (0 bg, 1 visible, 2 occluded).
        boxes: ``(P, 4) float`` positive RoIs, same pixel frame as ``labels``.
        matched: ``(P,) int64`` index of each RoI's GT in ``[0, N)``.
        size: output side M.

    Returns:
        ``(P, M, M) int64`` labels.
    """
    if boxes.shape[0] == 0:
        return torch.zeros((0, size, size), dtype=torch.int64, device=boxes.device)
    used, inverse = torch.unique(matched, return_inverse=True)
    used_labels = labels[used]
    # a comparison per class: cheaper than F.one_hot's scatter and its permuted copy
    one_hot = torch.stack([used_labels == c for c in range(NUM_MASK_CLASSES)], dim=1).float()
    # RoIAlign (adaptive sampling) of each RoI on its own GT's map. No gradient is needed here, so
    # torchvision's kernel (one pass over the samples) beats the separable products of roi_pool.
    rois = torch.cat([inverse[:, None].float(), boxes.float()], dim=1)
    resized = roi_align(one_hot, rois, size, spatial_scale=1.0, sampling_ratio=0, aligned=False)
    return channel_argmax(resized, dim=1)


def channel_argmax(x: Tensor, dim: int) -> Tensor:
    """``x.argmax(dim)`` for a short ``dim`` (the 3 mask classes): the first index of the largest
    value, int64, the other dims kept in order (no NaN expected).

    One elementwise comparison per channel: on the CPU ``argmax`` over a leading dim of 3 of an
    ``(3, H, W)`` tensor was 19x slower (1.9 ms against 0.1 ms at 90 x 110); pasting every
    detection's mask, about 3 % of inference.
    """
    channels = x.unbind(dim)
    best = channels[0]
    index = torch.zeros(best.shape, dtype=torch.int64, device=x.device)
    for c, values in enumerate(channels[1:], start=1):
        larger = values > best
        index[larger] = c
        best = torch.where(larger, values, best)
    return index


def paste_mask_labels(logits: Tensor, boxes: Tensor, image_size: tuple[int, int],
                      occluded_bias: float = 0.0) -> Tensor:
    """Resize each detection's mask logits to its box, argmax per pixel, place in the image.

    Args:
        logits: ``(D, 3, M, M) float`` fused mask logits (bg, visible, occluded).
        boxes: ``(D, 4) float`` boxes in pixels of the output image.
        image_size: ``(H, W)``.
        occluded_bias: added to the occluded logit before the argmax (0: the logits as they are).

    Returns:
        ``(D, H, W) uint8`` label maps; 0 (background) outside each box's cells
        (:func:`box_cells` at scale 1).
    """
    height, width = image_size
    out = torch.zeros((logits.shape[0], height, width), dtype=torch.uint8, device=logits.device)
    cells = box_cells(boxes, 1.0, height, width).tolist()
    if occluded_bias:  # bilinear resizing is linear and keeps constants: bias before or after is the same
        logits = logits.clone()
        logits[:, OCCLUDED] += occluded_bias
    for k, (x0, y0, x1, y1) in enumerate(cells):
        resized = F.interpolate(logits[k : k + 1], size=(y1 - y0, x1 - x0), mode="bilinear",
                                align_corners=False)
        out[k, y0:y1, x0:x1] = channel_argmax(resized[0], dim=0).to(torch.uint8)
    return out
