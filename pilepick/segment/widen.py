"""Start a model with a wider res5 head from trained weights, computing the same function.

A res5 of ``k x C`` channels (:attr:`~pilepick.segment.config.SegmenterConfig.res5_channels`)
is started from weights whose res5 has ``C``, by replicating units (the "Net2WiderNet" idea):

* every res5 tensor that makes channels (a convolution's output rows, a GroupNorm's weight and
  bias) repeats each old channel ``k`` times, in place (``c -> k c .. k c + k - 1``), so every new
  channel is a copy of an old one;
* every tensor that reads such channels (a res5 convolution's input columns, the box predictor's
  inputs, the mask deconvolution's inputs) splits each old weight over its ``k`` copies: ``w / k``
  plus zero-sum noise, so the sum over the copies, and so the function, stays the old one;
* GroupNorm keeps its number of groups, and each new group holds the copies of one old group's
  channels: its mean and variance are the old group's (BatchNorm's running statistics repeat).

The noise makes the copies' outgoing weights differ, so their gradients differ and the copies
grow apart in training; without it they would stay equal forever. The same generator seed gives
the same weights.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

from pilepick.errors import InvalidArgumentError

__all__ = ["RES5_PREFIX", "widen_res5"]

#: Name prefix of the res5 head's tensors in a segmenter's state dict.
RES5_PREFIX = "roi_heads.res5."
#: The modules after res5 that read its channels: (name, dim of the input channels in the weight).
_READERS = (("roi_heads.box_predictor.cls_score", 1), ("roi_heads.box_predictor.bbox_pred", 1),
            ("roi_heads.mask_deconv", 0))


def widen_res5(model: nn.Module, state: dict[str, Tensor], generator: torch.Generator,
               noise: float = 0.1) -> int:
    """Widen the res5 tensors of ``state`` (in place) to ``model``'s res5, an integer multiple wider.

    Args:
        model: the segmenter to load into (``roi_heads.res5`` and the readers named in this module).
        state: its state dict as trained with the narrower res5; changed in place.
        generator: the noise's random numbers (a seeded ``torch.Generator``).
        noise: standard deviation of the zero-sum noise on the split weights, as a fraction of
            each split weight's standard deviation.

    Returns:
        The factor ``k`` (1: the widths are equal and nothing was changed).

    Raises:
        InvalidArgumentError: the new width is not a multiple of the old, a tensor does not fit,
            or a GroupNorm's groups would change (then the function could not be kept).
    """
    own = model.state_dict()
    k = _factor(own, state)
    if k == 1:
        return 1
    modules = dict(model.named_modules())
    for name, module in modules.items():
        if not name.startswith(RES5_PREFIX[:-1]) or not list(module.parameters(recurse=False)):
            continue
        if isinstance(module, nn.GroupNorm):
            _check_groups(name, module, state[f"{name}.weight"].shape[0])
            _repeat(state, name, ("weight", "bias"), k)
        elif isinstance(module, nn.BatchNorm2d):
            _repeat(state, name, ("weight", "bias", "running_mean", "running_var"), k)
        elif isinstance(module, nn.Conv2d):
            key = f"{name}.weight"
            weight = state[key]
            if module.in_channels == k * weight.shape[1]:
                weight = _split(weight, 1, k, generator, noise)
            state[key] = weight.repeat_interleave(k, dim=0)
        else:
            raise InvalidArgumentError(f"cannot widen res5's {type(module).__name__} {name!r}")
    for name, dim in _READERS:
        key = f"{name}.weight"
        state[key] = _split(state[key], dim, k, generator, noise)
    for key, tensor in state.items():
        if tensor.shape != own[key].shape:
            raise InvalidArgumentError(f"widening res5 by {k} left {key!r} at {tuple(tensor.shape)}, "
                                       f"the model has {tuple(own[key].shape)}")
    return k


def _factor(own: dict[str, Tensor], state: dict[str, Tensor]) -> int:
    """res5's width ratio, read from its last norm layer's weight: ``model`` / ``state``."""
    keys = sorted(k for k in own if k.startswith(RES5_PREFIX) and k.endswith(".weight") and own[k].ndim == 1)
    if not keys or keys[-1] not in state:
        raise InvalidArgumentError(f"the initial weights have no res5 norm weight {keys[-1:]} to widen")
    new, old = own[keys[-1]].shape[0], state[keys[-1]].shape[0]
    if new % old:
        raise InvalidArgumentError(f"res5 can only be widened by an integer factor: the initial weights have "
                                   f"{old} channels, the model {new}")
    return new // old


def _repeat(state: dict[str, Tensor], name: str, fields: tuple[str, ...], k: int) -> None:
    """Repeat each channel of a norm layer's per-channel tensors ``k`` times, in place."""
    for field in fields:
        key = f"{name}.{field}"
        state[key] = state[key].repeat_interleave(k, dim=0)


def _check_groups(name: str, norm: nn.GroupNorm, old_channels: int) -> None:
    """The model's GroupNorm must have the groups the old one had (gcd(32, C) for the default norm)."""
    old_groups = math.gcd(32, old_channels)
    if norm.num_groups != old_groups:
        raise InvalidArgumentError(
            f"widening res5 changes {name!r} from {old_groups} GroupNorm groups to {norm.num_groups}, so its "
            "statistics and the function would change; choose a width with as many groups")


def _split(weight: Tensor, dim: int, k: int, generator: torch.Generator, noise: float) -> Tensor:
    """Each slice of ``weight`` along ``dim`` -> ``k`` slices that sum to it: ``w / k`` plus zero-sum
    noise of ``noise x std(w) / k``."""
    parts = weight.repeat_interleave(k, dim=dim) / k
    shape = list(parts.shape)
    shape[dim] //= k
    shape.insert(dim + 1, k)  # the copies of one old slice, next to each other
    draws = torch.randn(shape, generator=generator, dtype=weight.dtype)
    draws = draws - draws.mean(dim=dim + 1, keepdim=True)
    return parts + (noise * float(weight.std()) / k) * draws.reshape(parts.shape)
