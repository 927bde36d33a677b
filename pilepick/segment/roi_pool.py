"""RoIAlign as two small matrix products, for the C4 heads' many RoIs on a small feature map.

``torchvision.ops.roi_align`` loops over every RoI, channel and sample point; on the CPU its
backward is single-threaded and was about 9 % of a training step of the CPU preset (the fourth
largest cost after the res5 convolutions). Bilinear interpolation is separable: the value of an
RoI's output cell ``(p, q)`` is ``sum_h sum_w Y[p, h] F[c, h, w] X[q, w]``, with ``Y`` the
sampling weights of its rows (``(S, h)``, the average over the bin's sample rows of their
1-D bilinear weights) and ``X`` those of its columns (``(S, w)``). So one RoIAlign is
``Y @ F @ X^T``, two batched matrix products that run multi-threaded, in both directions, and
whose cost does not depend on the sampling ratio.

:func:`roi_align_separable` gives the same values as ``torchvision.ops.roi_align`` with
``aligned=False`` and a fixed ``sampling_ratio`` (tested to 1e-5), including its rules at the
border: a sample further than one cell outside the map contributes 0, one within that cell is
clamped to the edge, and an RoI is at least one cell wide and high.
"""

from __future__ import annotations

import torch
from torch import Tensor

from pilepick.core.errors import InvalidArgumentError

__all__ = ["axis_weights", "roi_align_separable"]


def axis_weights(start: Tensor, length: Tensor, bins: int, samples: int | Tensor, size: int) -> Tensor:
    """Averaged 1-D bilinear sampling weights of RoIs along one axis.

    Args:
        start: ``(R,)`` RoI start along the axis, in feature-map cells (float).
        length: ``(R,)`` RoI length in cells (already at least 1).
        bins: output bins along the axis (RoIAlign's output side).
        samples: sample points per bin along the axis: the sampling ratio, or ``(R,)`` int64
            counts per RoI (torchvision's adaptive ``ceil(length / bins)``).
        size: cells of the feature map along the axis.

    Returns:
        ``(R, bins, size)`` weights; row ``(r, b)`` sums to at most 1 (less where samples fall
        outside the map).
    """
    r = start.shape[0]
    counts = torch.as_tensor(samples, device=start.device).expand(r).to(start.dtype)  # (R,)
    most = int(counts.max()) if r else 1
    bin_size = length / bins                                               # (R,)
    index = torch.arange(most, dtype=start.dtype, device=start.device)
    offsets = (torch.arange(bins, dtype=start.dtype, device=start.device)[None, :, None]
               + (index[None, None, :] + 0.5) / counts[:, None, None])      # (R, bins, most)
    pos = start[:, None, None] + bin_size[:, None, None] * offsets         # (R, bins, most)
    valid = (pos >= -1.0) & (pos <= size) & (index < counts[:, None, None])
    pos = pos.clamp(min=0.0)
    low = pos.floor().long()
    at_edge = low >= size - 1
    low = torch.where(at_edge, torch.full_like(low, size - 1), low)
    pos = torch.where(at_edge, low.to(pos.dtype), pos)
    high = torch.where(at_edge, low, low + 1)
    frac = pos - low.to(pos.dtype)
    scale = valid.to(pos.dtype) / counts[:, None, None]
    weights = torch.zeros((r, bins, size), dtype=start.dtype, device=start.device)
    weights.scatter_add_(2, low, (1.0 - frac) * scale)
    weights.scatter_add_(2, high, frac * scale)
    return weights


def roi_align_separable(features: Tensor, boxes: list[Tensor], output_size: int,
                        spatial_scale: float, sampling_ratio: int) -> Tensor:
    """RoIAlign of per-image boxes, equal to ``torchvision.ops.roi_align(..., aligned=False)``.

    Args:
        features: ``(B, C, h, w)`` feature map.
        boxes: per image ``(R_i, 4)`` xyxy boxes in input pixels (no gradient flows to them).
        output_size: side S of the pooled output.
        spatial_scale: feature cells per input pixel (1/16 for C4).
        sampling_ratio: sample points per bin side (>= 1), or 0 for torchvision's adaptive
            ``ceil(roi side / output_size)`` per RoI.

    Returns:
        ``(sum R_i, C, S, S)``, dtype of ``features`` (autocast does not lower it, as it does
        not for torchvision's ``roi_align``); gradients flow to ``features``.
    """
    with torch.autocast(features.device.type, enabled=False):
        return _roi_align(features, boxes, output_size, spatial_scale, sampling_ratio)


def _roi_align(features: Tensor, boxes: list[Tensor], output_size: int, spatial_scale: float,
               sampling_ratio: int) -> Tensor:
    if features.ndim != 4 or len(boxes) != features.shape[0]:
        raise InvalidArgumentError(
            f"need (B, C, h, w) features and B box tensors, got {tuple(features.shape)} and "
            f"{len(boxes)} box tensors")
    if sampling_ratio < 0:
        raise InvalidArgumentError(f"sampling_ratio must be >= 0, got {sampling_ratio}")
    _, channels, height, width = features.shape
    outputs = []
    for image, image_boxes in enumerate(boxes):
        if image_boxes.shape[0] == 0:
            continue
        b = image_boxes.detach().to(features.dtype) * spatial_scale
        roi_w = (b[:, 2] - b[:, 0]).clamp(min=1.0)
        roi_h = (b[:, 3] - b[:, 1]).clamp(min=1.0)
        rows = axis_weights(b[:, 1], roi_h, output_size, _samples(roi_h, output_size, sampling_ratio), height)
        cols = axis_weights(b[:, 0], roi_w, output_size, _samples(roi_w, output_size, sampling_ratio), width)
        r = rows.shape[0]
        # Columns first, for every RoI in one product: (C h, w) x (w, R S) -> (C, h, R, S)
        by_col = features[image].reshape(channels * height, width) @ cols.reshape(r * output_size, width).T
        by_col = by_col.view(channels, height, r, output_size).permute(2, 1, 0, 3)
        # then rows, per RoI: (R, S, h) x (R, h, C S) -> (R, S, C, S) -> (R, C, S, S)
        pooled = rows @ by_col.reshape(r, height, channels * output_size)
        outputs.append(pooled.view(r, output_size, channels, output_size).transpose(1, 2))
    if not outputs:
        return features.new_zeros((0, channels, output_size, output_size))
    return torch.cat(outputs)


def _samples(length: Tensor, bins: int, sampling_ratio: int) -> int | Tensor:
    """Sample points per bin: the fixed ratio, or (0) ``ceil(length / bins)`` per RoI."""
    if sampling_ratio > 0:
        return sampling_ratio
    return torch.ceil(length / bins).long().clamp(min=1)
