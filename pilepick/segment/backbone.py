"""ResNet C4 trunk (conv1 .. res4, stride 16) and the res5 RoI head, from torchvision blocks.

At the standard width (``base_width=64``) the network is ``torchvision.models.resnetXX``
(``weights=None``) with its norm layers swapped; narrower widths (for tests) are built
from the same torchvision ``BasicBlock`` / ``Bottleneck`` classes. res5 (``layer4``) runs at
stride 1, as in the authors' code: 7x7 RoI features in, 7x7 out, with its GroupNorm and
convolutions swapped for :mod:`pilepick.segment.roi_layers`' (the same parameters; faster in
bf16 on the channels-last RoI batch). conv1 takes 3 input channels
(RGB) or 4 (RGB-D, :attr:`~pilepick.segment.config.SegmenterConfig.input_channels`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torchvision
from torch import nn
from torchvision.models.resnet import BasicBlock, Bottleneck

from pilepick.core.errors import InvalidArgumentError
from pilepick.segment.roi_layers import use_roi_layers

__all__ = ["ResNetParts", "build_resnet_parts", "count_parameters", "group_count", "norm_layer_factory"]

_LAYERS: dict[str, tuple[type[nn.Module], tuple[int, int, int, int]]] = {
    "resnet18": (BasicBlock, (2, 2, 2, 2)),
    "resnet34": (BasicBlock, (3, 4, 6, 3)),
    "resnet50": (Bottleneck, (3, 4, 6, 3)),
    "resnet101": (Bottleneck, (3, 4, 23, 3)),
}


@dataclass
class ResNetParts:
    """The pieces of a ResNet used by the C4 Mask R-CNN.

    Attributes:
        trunk: conv1, norm, ReLU, max-pool, res2, res3, res4: ``(B, in_channels, H, W)`` ->
            ``(B, c4_channels, H/16, W/16)``.
        res5: ``(R, c4_channels, S, S)`` -> ``(R, res5_channels, S, S)`` (stride 1).
        c4_channels, res5_channels: channel counts.
    """

    trunk: nn.Sequential
    res5: nn.Sequential
    c4_channels: int
    res5_channels: int


def group_count(channels: int) -> int:
    """GroupNorm groups for ``channels`` channels: gcd(32, C) (32 for every standard width)."""
    return math.gcd(32, channels)


def norm_layer_factory(norm: str) -> Callable[[int], nn.Module]:
    """``"group"`` -> GroupNorm with :func:`group_count` groups; ``"batch"`` -> BatchNorm2d."""
    if norm == "group":
        return lambda channels: nn.GroupNorm(group_count(channels), channels)
    if norm == "batch":
        return nn.BatchNorm2d
    raise InvalidArgumentError(f"norm must be 'group' or 'batch', got {norm!r}")


def build_resnet_parts(backbone: str, base_width: int = 64, norm: str = "group", in_channels: int = 3,
                       res5_channels: int | None = None) -> ResNetParts:
    """Build the C4 trunk (conv1 taking ``in_channels``) and the stride-1 res5 of ``backbone``
    (random init), res5 with ``res5_channels`` output channels (None: the trunk's width,
    ``8 x base_width x expansion``)."""
    if backbone not in _LAYERS:
        raise InvalidArgumentError(f"backbone must be one of {tuple(_LAYERS)}, got {backbone!r}")
    if in_channels not in (3, 4):
        raise InvalidArgumentError(f"in_channels must be 3 (RGB) or 4 (RGB-D), got {in_channels!r}")
    norm_layer = norm_layer_factory(norm)
    block, layers = _LAYERS[backbone]
    expansion = block.expansion  # type: ignore[attr-defined]
    c4_channels = 4 * base_width * expansion
    standard = 8 * base_width * expansion
    res5_channels = standard if res5_channels is None else res5_channels
    if base_width == 64:
        net = getattr(torchvision.models, backbone)(weights=None, norm_layer=norm_layer)
        if in_channels != 3:
            net.conv1 = _conv1(in_channels, base_width)
            nn.init.kaiming_normal_(net.conv1.weight, mode="fan_out", nonlinearity="relu")
    else:
        net = _narrow_resnet(backbone, base_width, norm_layer, in_channels)
    if res5_channels != standard:  # drawn after the standard net, so the default's init is unchanged
        net.layer4, _ = _stage(block, c4_channels, res5_channels // expansion, layers[3], 2, norm_layer)
        _kaiming_init(net.layer4)
    _set_first_block_stride_1(net.layer4)
    use_roi_layers(net.layer4)  # faster bf16 kernels for the channels-last RoI batch, same parameters
    trunk = nn.Sequential(net.conv1, net.bn1, net.relu, net.maxpool, net.layer1, net.layer2, net.layer3)
    return ResNetParts(
        trunk=trunk,
        res5=net.layer4,
        c4_channels=c4_channels,
        res5_channels=res5_channels,
    )


class _Net(nn.Module):
    """Holder with torchvision ResNet's attribute names."""


def _conv1(in_channels: int, width: int) -> nn.Conv2d:
    """ResNet's stem convolution: 7x7, stride 2, no bias."""
    return nn.Conv2d(in_channels, width, kernel_size=7, stride=2, padding=3, bias=False)


def _narrow_resnet(backbone: str, width: int, norm_layer: Callable[[int], nn.Module], in_channels: int = 3
                   ) -> nn.Module:
    if width < 1:
        raise InvalidArgumentError(f"base_width must be >= 1, got {width}")
    block, layers = _LAYERS[backbone]
    net = _Net()
    net.conv1 = _conv1(in_channels, width)
    net.bn1 = norm_layer(width)
    net.relu = nn.ReLU(inplace=True)
    net.maxpool = nn.MaxPool2d(kernel_size=3, stride=2, padding=1)
    inplanes = width
    for k, (blocks, stride) in enumerate(zip(layers, (1, 2, 2, 2))):
        stage, inplanes = _stage(block, inplanes, width * 2**k, blocks, stride, norm_layer)
        setattr(net, f"layer{k + 1}", stage)
    _kaiming_init(net)
    return net


def _kaiming_init(module: nn.Module) -> None:
    """torchvision ResNet's initialisation of the convolutions (norm layers start at 1 / 0)."""
    for m in module.modules():
        if isinstance(m, nn.Conv2d):
            nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")


def _stage(
    block: type[nn.Module], inplanes: int, planes: int, blocks: int, stride: int,
    norm_layer: Callable[[int], nn.Module],
) -> tuple[nn.Sequential, int]:
    out = planes * block.expansion  # type: ignore[attr-defined]
    downsample = None
    if stride != 1 or inplanes != out:
        downsample = nn.Sequential(
            nn.Conv2d(inplanes, out, kernel_size=1, stride=stride, bias=False), norm_layer(out)
        )
    layers = [block(inplanes, planes, stride, downsample, norm_layer=norm_layer)]
    layers += [block(out, planes, norm_layer=norm_layer) for _ in range(1, blocks)]
    return nn.Sequential(*layers), out


def _set_first_block_stride_1(stage: nn.Sequential) -> None:
    """Make res5 keep its input size: its only strided convs are in the first block."""
    for m in stage[0].modules():
        if isinstance(m, nn.Conv2d) and m.stride != (1, 1):
            m.stride = (1, 1)


def count_parameters(module: nn.Module) -> int:
    """Number of scalar parameters of ``module``."""
    return sum(p.numel() for p in module.parameters())

