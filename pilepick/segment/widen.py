"""Start a wider model from trained weights, computing the same function.

A model whose trunk (:attr:`~pilepick.segment.config.SegmenterConfig.base_width`) or res5 head
(:attr:`~pilepick.segment.config.SegmenterConfig.res5_channels`) is an integer factor ``k``
wider than the weights' is started from them by replicating units (the "Net2WiderNet" idea):

* every tensor that makes widened channels (a convolution's output rows and bias, a norm
  layer's per-channel tensors) repeats each old channel ``k`` times, in place
  (``c -> k c .. k c + k - 1``), so every new channel is a copy of an old one;
* every tensor that reads widened channels (a convolution's or linear layer's input columns, a
  transposed convolution's input rows) splits each old weight over its ``k`` copies: ``w / k``
  plus zero-sum noise, so the sum over the copies, and so the function, stays the old one;
* each new GroupNorm group holds the copies of one old group's channels (or of one channel that
  was a group alone), so its mean and variance are the old group's; a width that would mix groups
  is refused (BatchNorm's running statistics repeat).

Which dimension of which tensor is widened is read from the two shapes (the old one and the
model's), so the trunk, the RPN, res5 and the heads need no list; the relook convolution reads the
density map's 3 channels (kept) before the C4 features (widened). The noise makes the copies'
outgoing weights differ, so their gradients differ and the copies grow apart in training; without
it they would stay equal forever. The same generator seed gives the same weights.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from pilepick.core.errors import InvalidArgumentError
from pilepick.segment.backbone import group_count
from pilepick.segment.masks import NUM_MASK_CLASSES
from pilepick.segment.model import OcclusionMaskRCNN

__all__ = ["widen_state"]

#: Input channels at the start of a module's input that are not widened: the relook convolution
#: reads the density map's channels, then the C4 features.
_LEADING_KEPT = {"roi_heads.relook_conv": NUM_MASK_CLASSES}


def widen_state(model: OcclusionMaskRCNN, state: dict[str, Tensor], generator: torch.Generator,
                noise: float = 0.1) -> list[str]:
    """Widen the tensors of ``state`` (in place) to ``model``'s shapes, integer multiples wider.

    Args:
        model: the wider segmenter to load into (an :class:`OcclusionMaskRCNN`; the ``maskrcnn``
            peer's MLP box head reads flattened RoIs, which channel copies do not fit).
        state: a state dict of the same architecture at a narrower width; changed in place.
        generator: the noise's random numbers (a seeded ``torch.Generator``).
        noise: standard deviation of the zero-sum noise on the split weights, as a fraction of
            each split weight's standard deviation.

    Returns:
        The names of the tensors changed (empty: the widths are equal).

    Raises:
        InvalidArgumentError: a width is not an integer multiple of the old one, a module cannot
            be widened, or a GroupNorm's groups would change (then the function could not be kept).
    """
    if not isinstance(model, OcclusionMaskRCNN):
        raise InvalidArgumentError(f"only an OcclusionMaskRCNN can be widened from narrower weights, got "
                                   f"{type(model).__name__}")
    own = model.state_dict()
    before = {k: v.shape for k, v in state.items()}
    for name, module in model.named_modules():
        if not list(module.parameters(recurse=False)) or f"{name}.weight" not in state:
            continue
        if isinstance(module, (nn.GroupNorm, nn.BatchNorm2d)):
            _widen_norm(name, module, state, own)
        elif isinstance(module, (nn.Conv2d, nn.Linear, nn.ConvTranspose2d)):
            _widen_layer(name, module, state, own, generator, noise)
        elif state[f"{name}.weight"].shape != own[f"{name}.weight"].shape:
            raise InvalidArgumentError(f"cannot widen the {type(module).__name__} {name!r}")
    for key, tensor in state.items():
        if key in own and tensor.shape != own[key].shape:
            raise InvalidArgumentError(f"widening left {key!r} at {tuple(tensor.shape)}, the model has "
                                       f"{tuple(own[key].shape)}")
    return sorted(k for k in state if k in before and state[k].shape != before[k])


def _factor(name: str, old: int, new: int) -> int:
    if new % old:
        raise InvalidArgumentError(f"{name!r} can only be widened by an integer factor: the initial weights have "
                                   f"{old} channels, the model {new}")
    return new // old


def _widen_norm(name: str, module: nn.Module, state: dict[str, Tensor], own: dict[str, Tensor]) -> None:
    old, new = state[f"{name}.weight"].shape[0], own[f"{name}.weight"].shape[0]
    k = _factor(name, old, new)
    if k == 1:
        return
    if isinstance(module, nn.GroupNorm):
        _check_groups(name, module.num_groups, old, new)
        fields: tuple[str, ...] = ("weight", "bias")
    else:
        fields = ("weight", "bias", "running_mean", "running_var")
    for field in fields:
        state[f"{name}.{field}"] = state[f"{name}.{field}"].repeat_interleave(k, dim=0)


def _check_groups(name: str, new_groups: int, old: int, new: int) -> None:
    """The function is kept when each new group holds every copy of one old group's channels, or
    copies of one channel whose old group held it alone."""
    old_groups = group_count(old)
    k, old_size, new_size = new // old, old // old_groups, new // new_groups
    if new_size != k * old_size and not (old_size == 1 and k % new_size == 0):
        raise InvalidArgumentError(
            f"widening {name!r} changes it from {old_groups} GroupNorm groups of {old_size} channels to {new_groups} "
            f"of {new_size}, so its statistics and the function would change; choose another width")


def _widen_layer(name: str, module: nn.Module, state: dict[str, Tensor], own: dict[str, Tensor],
                 generator: torch.Generator, noise: float) -> None:
    """Split the input columns, then repeat the output rows (and the bias) of one layer."""
    in_dim, out_dim = (0, 1) if isinstance(module, nn.ConvTranspose2d) else (1, 0)
    key = f"{name}.weight"
    weight, target = state[key], own[key]
    kept = _LEADING_KEPT.get(name, 0)
    k_in = _factor(name, weight.shape[in_dim] - kept, target.shape[in_dim] - kept)
    if k_in > 1:
        head, tail = weight.split([kept, weight.shape[in_dim] - kept], dim=in_dim)
        weight = torch.cat([head, _split(tail, in_dim, k_in, generator, noise)], dim=in_dim)
    k_out = _factor(name, weight.shape[out_dim], target.shape[out_dim])
    state[key] = weight.repeat_interleave(k_out, dim=out_dim)
    bias = f"{name}.bias"
    if k_out > 1 and bias in state:
        state[bias] = state[bias].repeat_interleave(k_out, dim=0)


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
