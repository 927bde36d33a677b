"""Tests for pilepick.segment.roi_pool: RoIAlign as two matrix products equals torchvision's."""

from __future__ import annotations

import pytest
import torch
from torchvision.ops import roi_align

from pilepick.core.errors import InvalidArgumentError
from pilepick.segment.roi_pool import axis_weights, roi_align_separable


def _boxes(gen: torch.Generator, n: int, width: float, height: float) -> torch.Tensor:
    xy = torch.rand(n, 2, generator=gen, dtype=torch.float64) * torch.tensor([width + 40, height + 40]) - 20
    wh = torch.rand(n, 2, generator=gen, dtype=torch.float64) * width / 2 + 0.1
    boxes = torch.cat([xy, xy + wh], dim=1)
    # wholly outside the map, across its far corner, and smaller than one cell
    boxes[0] = torch.tensor([-30.0, -30.0, -17.0, -18.0])
    boxes[1] = torch.tensor([width - 20, height - 10, width + 10, height + 20])
    boxes[2] = torch.tensor([10.0, 10.0, 10.5, 10.5])
    return boxes


@pytest.mark.parametrize("sampling_ratio, scale, size", [(2, 1 / 16, 7), (1, 1 / 16, 7), (0, 1.0, 14)])
def test_equals_torchvision_forward_and_backward(sampling_ratio: int, scale: float, size: int) -> None:
    gen = torch.Generator().manual_seed(0)
    h, w = (16, 20) if scale < 1 else (60, 80)
    features = torch.randn(2, 5, h, w, generator=gen, dtype=torch.float64, requires_grad=True)
    boxes = [_boxes(gen, 12, w / scale, h / scale) for _ in range(2)]
    expected = roi_align(features, boxes, size, spatial_scale=scale,
                         sampling_ratio=sampling_ratio if sampling_ratio else -1, aligned=False)
    got = roi_align_separable(features, boxes, size, scale, sampling_ratio)
    torch.testing.assert_close(got, expected, rtol=0, atol=1e-10)
    grad = torch.randn(expected.shape, generator=gen, dtype=torch.float64)
    (g_expected,) = torch.autograd.grad((expected * grad).sum(), features)
    (g_got,) = torch.autograd.grad((got * grad).sum(), features)
    torch.testing.assert_close(g_got, g_expected, rtol=0, atol=1e-10)


def test_empty_images_and_autocast_keep_float32() -> None:
    features = torch.randn(2, 3, 8, 8)
    boxes = [torch.zeros((0, 4)), torch.tensor([[0.0, 0.0, 64.0, 64.0]])]
    with torch.autocast("cpu", dtype=torch.bfloat16):
        out = roi_align_separable(features, boxes, 7, 1 / 8, 2)
    assert out.shape == (1, 3, 7, 7) and out.dtype == torch.float32
    none = roi_align_separable(features, [torch.zeros((0, 4))] * 2, 7, 1 / 8, 2)
    assert none.shape == (0, 3, 7, 7)


def test_axis_weights_average_the_samples_of_each_bin() -> None:
    # one RoI over cells [1, 3) in 2 bins of 1 cell, 2 samples each: at 1.25, 1.75 and 2.25, 2.75
    weights = axis_weights(torch.tensor([1.0]), torch.tensor([2.0]), bins=2, samples=2, size=4)
    expected = torch.tensor([[[0.0, 0.5, 0.5, 0.0], [0.0, 0.0, 0.5, 0.5]]])
    torch.testing.assert_close(weights, expected)


def test_bad_arguments_are_named() -> None:
    with pytest.raises(InvalidArgumentError, match="B box tensors"):
        roi_align_separable(torch.zeros(2, 3, 4, 4), [torch.zeros((1, 4))], 7, 1.0, 2)
    with pytest.raises(InvalidArgumentError, match="sampling_ratio"):
        roi_align_separable(torch.zeros(1, 3, 4, 4), [torch.zeros((1, 4))], 7, 1.0, -1)
