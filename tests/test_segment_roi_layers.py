"""Tests for pilepick.segment.roi_layers: res5's faster bf16 layers compute the stock layers' values."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from pilepick.segment.backbone import build_resnet_parts
from pilepick.segment.precision import bf16_supported
from pilepick.segment.roi_layers import RoIConv2d, RoIGroupNorm, _patch_weight_grad, use_roi_layers

CL = torch.channels_last


def _rois(gen: torch.Generator, r: int, c: int, h: int = 7, w: int = 7, dtype=torch.float32) -> torch.Tensor:
    return torch.randn(r, c, h, w, generator=gen).to(dtype).contiguous(memory_format=CL)


def _pair_conv(c_in: int, c_out: int, kernel: int = 3, bias: bool = False) -> tuple[nn.Conv2d, RoIConv2d]:
    stock = nn.Conv2d(c_in, c_out, kernel, padding=kernel // 2, bias=bias)
    fast = RoIConv2d(c_in, c_out, kernel, padding=kernel // 2, bias=bias)
    fast.load_state_dict(stock.state_dict())
    return stock, fast


def _forward_backward(layer: nn.Module, x: torch.Tensor, grad: torch.Tensor, bf16: bool
                      ) -> tuple[torch.Tensor, torch.Tensor, list[torch.Tensor]]:
    x = x.detach().clone().requires_grad_()
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        y = layer(x)
    y.backward(grad.to(y.dtype))
    grads = [p.grad.clone() for p in layer.parameters()]
    layer.zero_grad(set_to_none=True)
    return y.detach(), x.grad.detach(), grads


def test_patch_weight_grad_is_the_convolution_weight_gradient() -> None:
    gen = torch.Generator().manual_seed(0)
    for r, c, o, h, w in ((5, 3, 4, 7, 7), (1, 2, 3, 5, 9)):
        x = torch.randn(r, c, h, w, generator=gen, dtype=torch.float64).contiguous(memory_format=CL)
        grad = torch.randn(r, o, h, w, generator=gen, dtype=torch.float64).contiguous(memory_format=CL)
        expected = torch.nn.grad.conv2d_weight(x, (o, c, 3, 3), grad, padding=1)
        torch.testing.assert_close(_patch_weight_grad(x, grad), expected, rtol=0, atol=1e-10)


def _bf16_pair() -> tuple[torch.Tensor, torch.Tensor, tuple, tuple]:
    """A 64 -> 32 channel RoI batch through the stock and the fast 3x3 convolution under bf16
    autocast: the input, the output gradient, and each layer's ``(y, input grad, [weight grad])``."""
    gen = torch.Generator().manual_seed(1)
    stock, fast = _pair_conv(64, 32)
    x, grad = _rois(gen, 40, 64), _rois(gen, 40, 32)
    return x, grad, _forward_backward(stock, x, grad, bf16=True), _forward_backward(fast, x, grad, bf16=True)


def test_conv_under_bf16_autocast_matches_the_stock_layer() -> None:
    x, grad, (y0, gx0, (gw0,)), (y1, gx1, (gw1,)) = _bf16_pair()
    assert y1.dtype == torch.bfloat16 and y1.is_contiguous(memory_format=CL)
    torch.testing.assert_close(y1, y0, rtol=0, atol=0)          # the same oneDNN forward
    assert (gx1 - gx0).abs().max() <= 1e-3 * gx0.abs().max()   # and its input gradient
    assert gw1.dtype == torch.float32                            # into the float32 parameter
    exact = _exact_weight_grad(x, grad, gw1.shape)
    assert (gw1 - exact).abs().max() <= 1e-2 * exact.abs().max()  # bf16 rounding of a 1960-term sum
    assert not torch.equal(gw1, gw0)                             # the other path did run


def _exact_weight_grad(x: torch.Tensor, grad: torch.Tensor, shape: torch.Size) -> torch.Tensor:
    """The 3x3 convolution's weight gradient in float64 from the bf16-rounded input and output gradient."""
    x64, g64 = (t.to(torch.bfloat16).double() for t in (x, grad))
    return torch.nn.grad.conv2d_weight(x64, tuple(shape), g64, padding=1).float()


@pytest.mark.skipif(not bf16_supported("cpu"), reason="needs native bf16 (AVX-512 bf16 or AMX): the stock layer's "
                    "emulated bf16 weight gradient is itself off by about 1.6 % of its largest entry on an AVX2 CPU")
def test_conv_weight_grad_under_bf16_matches_the_native_stock_layer() -> None:
    _, _, (_, _, (gw0,)), (_, _, (gw1,)) = _bf16_pair()
    assert (gw1 - gw0).abs().max() <= 1e-2 * gw0.abs().max()


def test_conv_outside_its_case_is_the_stock_layer_bit_for_bit() -> None:
    gen = torch.Generator().manual_seed(2)
    cases = [
        (_pair_conv(8, 6), _rois(gen, 4, 8), _rois(gen, 4, 6), False),              # float32
        (_pair_conv(8, 6), _rois(gen, 4, 8).contiguous(), _rois(gen, 4, 6), True),  # NCHW input
        (_pair_conv(8, 6, kernel=1), _rois(gen, 4, 8), _rois(gen, 4, 6), True),     # 1x1
        (_pair_conv(8, 6, bias=True), _rois(gen, 4, 8), _rois(gen, 4, 6), True),    # with a bias
    ]
    for (stock, fast), x, grad, bf16 in cases:
        expected = _forward_backward(stock, x, grad, bf16)
        got = _forward_backward(fast, x, grad, bf16)
        for a, b in zip(got[:2] + tuple(got[2]), expected[:2] + tuple(expected[2])):
            torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_group_norm_matches_the_stock_layer() -> None:
    gen = torch.Generator().manual_seed(3)
    stock = nn.GroupNorm(8, 32)
    with torch.no_grad():
        stock.weight.normal_(generator=gen)
        stock.bias.normal_(generator=gen)
    fast = RoIGroupNorm(8, 32)
    fast.load_state_dict(stock.state_dict())
    x32, grad32 = _rois(gen, 20, 32) * 3 + 1, _rois(gen, 20, 32)
    for a, b in zip(_forward_backward(fast, x32, grad32, False)[:2], _forward_backward(stock, x32, grad32, False)[:2]):
        torch.testing.assert_close(a, b, rtol=0, atol=0)                  # float32: the stock layer
    x, grad = x32.bfloat16(), grad32.bfloat16()
    y0, gx0, gp0 = _forward_backward(stock, x, grad, False)
    y1, gx1, gp1 = _forward_backward(fast, x, grad, False)
    assert y1.dtype == torch.bfloat16 and y1.is_contiguous(memory_format=CL)
    torch.testing.assert_close(y1.float(), y0.float(), rtol=1e-2, atol=1e-2)
    torch.testing.assert_close(gx1.float(), gx0.float(), rtol=1e-2, atol=2e-2)
    for a, b in zip(gp1, gp0):
        assert (a - b).abs().max() <= 1e-2 * b.abs().max()


def test_use_roi_layers_keeps_parameters_and_draws_no_random_number() -> None:
    torch.manual_seed(0)
    parts = build_resnet_parts("resnet18", base_width=8)
    res5 = parts.res5
    kinds = {type(m) for m in res5.modules()}
    assert RoIConv2d in kinds and RoIGroupNorm in kinds and nn.Conv2d not in kinds and nn.GroupNorm not in kinds
    assert all(type(m) is not RoIConv2d for m in parts.trunk.modules())  # the trunk keeps the stock layers

    stock = nn.Sequential(nn.Conv2d(4, 8, 3, padding=1, bias=False), nn.GroupNorm(2, 8), nn.ReLU(),
                          nn.Sequential(nn.Conv2d(8, 8, 1), nn.BatchNorm2d(8)))
    before = {name: p for name, p in stock.named_parameters()}
    state = torch.random.get_rng_state()
    swapped = use_roi_layers(stock)
    assert torch.equal(torch.random.get_rng_state(), state)
    assert swapped is stock
    assert [type(m) for m in stock.modules()][1:] == [RoIConv2d, RoIGroupNorm, nn.ReLU, nn.Sequential, RoIConv2d,
                                                      nn.BatchNorm2d]
    after = dict(stock.named_parameters())
    assert after.keys() == before.keys() and all(after[k] is before[k] for k in before)
