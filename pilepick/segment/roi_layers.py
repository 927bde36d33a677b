"""res5's layers for the channels-last RoI batch in bfloat16: the same functions, faster on the CPU.

res5 runs on the sampled RoIs, ``(R, C, 7, 7)`` maps in channels-last memory
(:meth:`~pilepick.segment.heads.OcclusionRoIHeads.roi_features`), and under bf16 autocast
two of PyTorch's CPU kernels are slow on that batch (2 threads, R = 128, C = 256, the
development machine's AVX-512 / AMX CPU; ``torch.profiler`` of the training step):

* GroupNorm on a channels-last bf16 tensor: 3.6 ms forward and 4.5 ms backward, against 0.6
  and 1.2 ms on the same tensor in NCHW. :class:`RoIGroupNorm` computes such an input in NCHW
  and hands the result back channels-last (the copies cost less than they save).
* oneDNN's weight gradient of a 3x3 convolution: 12.2 ms, where the forward takes 3.2 ms and
  the input gradient 3.4 ms for the same arithmetic. :class:`RoIConv2d` computes it as one
  matrix product of the output gradient with the input's 3x3 patches (im2col): 7.5 ms with
  the copies that gather the patches and lay out the gradient. Forward and input gradient stay
  oneDNN's.

Both take their fast path only for a channels-last 4-D CPU input in bf16 (or under bf16
autocast for the convolution; only the CPU's kernels were measured); any other input gets the
``nn.GroupNorm`` / ``nn.Conv2d`` they subclass, bit for bit, so float32 training and inference
(and anything on a GPU) are unchanged. The values are those of the stock layers up to bf16
rounding (tested). The parameters and their names are the stock layers', so weight files do not
change; :func:`use_roi_layers` swaps them into a module.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = ["RoIConv2d", "RoIGroupNorm", "use_roi_layers"]

_LOW_PRECISION = (torch.bfloat16, torch.float16)


def _channels_last_only(x: Tensor) -> bool:
    """A 4-D tensor laid out channels-last and not also NCHW-contiguous (as C = 1 or 1x1 maps are)."""
    return x.dim() == 4 and x.is_contiguous(memory_format=torch.channels_last) and not x.is_contiguous()


class RoIGroupNorm(nn.GroupNorm):
    """``nn.GroupNorm`` that normalises a channels-last bf16 / fp16 ``(R, C, H, W)`` CPU input in
    NCHW memory and returns it channels-last (see the module docstring)."""

    def forward(self, x: Tensor) -> Tensor:  # noqa: D102
        if x.device.type == "cpu" and x.dtype in _LOW_PRECISION and _channels_last_only(x):
            y = F.group_norm(x.contiguous(), self.num_groups, self.weight, self.bias, self.eps)
            return y.contiguous(memory_format=torch.channels_last)
        return super().forward(x)


class _Conv3x3PatchGrad(torch.autograd.Function):
    """3x3 convolution, stride 1, padding 1, no bias: oneDNN's forward and input gradient, the
    weight gradient as a matrix product with the input's patches."""

    @staticmethod
    def forward(ctx, x: Tensor, weight: Tensor) -> Tensor:  # type: ignore[override]
        ctx.save_for_backward(x, weight)
        return F.conv2d(x, weight, padding=1)

    @staticmethod
    def backward(ctx, grad: Tensor) -> tuple[Tensor | None, Tensor | None]:  # type: ignore[override]
        x, weight = ctx.saved_tensors
        grad_x = grad_w = None
        if ctx.needs_input_grad[0]:
            grad_x = torch.ops.aten.convolution_backward(
                grad, x, weight, None, [1, 1], [1, 1], [1, 1], False, [0, 0], 1, [True, False, False])[0]
        if ctx.needs_input_grad[1]:
            grad_w = _patch_weight_grad(x, grad)
        return grad_x, grad_w


def _patch_weight_grad(x: Tensor, grad: Tensor) -> Tensor:
    """Weight gradient ``(O, C, 3, 3)`` of a 3x3 / stride 1 / padding 1 convolution from its input
    ``(R, C, H, W)`` and output gradient ``(R, O, H, W)``: ``grad (O, R H W) @ patches (R H W, 9 C)``.

    The patches are one strided view of the zero-padded channels-last input, copied once; the
    gradient's rows are made contiguous first (the product is 1.6x slower on the transposed view)."""
    r, c, h, w = x.shape
    padded = F.pad(x.permute(0, 2, 3, 1), (0, 0, 1, 1, 1, 1))                     # (R, H+2, W+2, C)
    s = padded.stride()
    patches = padded.as_strided((r, h, w, 3, 3, c), (s[0], s[1], s[2], s[1], s[2], s[3]))
    rows = grad.permute(1, 0, 2, 3).reshape(grad.shape[1], r * h * w).contiguous()  # (O, R H W)
    return (rows @ patches.reshape(r * h * w, 9 * c)).view(-1, 3, 3, c).permute(0, 3, 1, 2)


class RoIConv2d(nn.Conv2d):
    """``nn.Conv2d`` whose 3x3 / stride 1 / padding 1 / bias-free case, on a channels-last input
    under CPU bf16 autocast, takes its weight gradient by im2col (see the module docstring)."""

    def forward(self, x: Tensor) -> Tensor:  # noqa: D102
        if self._patch_path(x):
            dtype = torch.get_autocast_dtype("cpu")
            with torch.autocast("cpu", enabled=False):
                return _Conv3x3PatchGrad.apply(x.to(dtype), self.weight.to(dtype))
        return super().forward(x)

    def _patch_path(self, x: Tensor) -> bool:
        return (x.device.type == "cpu" and torch.is_autocast_enabled("cpu")
                and torch.get_autocast_dtype("cpu") in _LOW_PRECISION and _channels_last_only(x)
                and self.kernel_size == (3, 3) and self.stride == (1, 1) and self.padding == (1, 1)
                and self.dilation == (1, 1) and self.groups == 1 and self.bias is None
                and self.padding_mode == "zeros")


def use_roi_layers(module: nn.Module) -> nn.Module:
    """Swap every ``nn.GroupNorm`` and ``nn.Conv2d`` inside ``module`` (in place) for a
    :class:`RoIGroupNorm` / :class:`RoIConv2d` holding the same parameter objects (so names,
    values and initialisation are kept, and no random number is drawn: the new layers are built
    on the meta device before taking the parameters); return ``module``."""
    for name, child in module.named_children():
        if type(child) is nn.GroupNorm:
            new: nn.Module = RoIGroupNorm(child.num_groups, child.num_channels, child.eps, child.affine,
                                          device="meta")
        elif type(child) is nn.Conv2d:
            new = RoIConv2d(child.in_channels, child.out_channels, child.kernel_size,  # type: ignore[arg-type]
                            child.stride, child.padding, child.dilation,  # type: ignore[arg-type]
                            child.groups, child.bias is not None, child.padding_mode, device="meta")
        else:
            use_roi_layers(child)
            continue
        for pname, param in child.named_parameters(recurse=False):
            setattr(new, pname, param)
        new.train(child.training)
        setattr(module, name, new)
    return module
