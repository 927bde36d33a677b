"""Arithmetic precision of the segmenter's forward pass: float32, or bfloat16 autocast.

Weights, gradients and the optimizer stay float32 either way; under bf16 autocast the convolutions
and matrix products run in bfloat16 while RoIAlign, box decoding, the mask logits handed out and
the losses stay float32 (:mod:`pilepick.segment.heads`, :mod:`pilepick.segment.rpn`).

Training defaults to bf16 where the device computes it natively (:func:`default_precision`);
inference defaults to float32, the precision every reported result was measured at, and takes
``bf16`` as an option (``pilepick eval --precision``, ``LearnedPerception(precision=...)``).
bf16 asked for on a device without native bfloat16 runs, emulated and several times slower than
float32, with a :class:`SlowPrecisionWarning`.
"""

from __future__ import annotations

import contextlib
import functools
import warnings

import torch

from pilepick.core.errors import InvalidArgumentError

__all__ = ["PRECISIONS", "SlowPrecisionWarning", "autocast", "bf16_supported", "check_precision",
           "default_precision"]

#: The precisions a forward pass can run at.
PRECISIONS = ("fp32", "bf16")


class SlowPrecisionWarning(UserWarning):
    """bf16 autocast was asked for on a device that does not compute bfloat16 natively."""


@functools.lru_cache(maxsize=None)
def bf16_supported(device: str = "cpu") -> bool:
    """Whether ``device`` computes bfloat16 natively (CPU: AVX-512 bf16 or AMX, as oneDNN
    reports it; CUDA: compute capability 8.0 or newer)."""
    if torch.device(device).type == "cuda":
        return torch.cuda.is_available() and torch.cuda.is_bf16_supported()
    return bool(torch.backends.mkldnn.is_available() and torch.ops.mkldnn._is_mkldnn_bf16_supported())


def default_precision(device: str = "cpu") -> str:
    """``"bf16"`` where the device supports it (measured 2x faster per training step on the
    2-core development CPU, at the same validation mPQ), else ``"fp32"``."""
    return "bf16" if bf16_supported(device) else "fp32"


def check_precision(precision: str) -> str:
    """``precision`` if it is one of :data:`PRECISIONS`, else InvalidArgumentError naming it."""
    if precision not in PRECISIONS:
        raise InvalidArgumentError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    return precision


def autocast(precision: str, device_type: str) -> contextlib.AbstractContextManager[object]:
    """The context to run a forward pass in: bf16 autocast on ``device_type`` (``"cpu"``,
    ``"cuda"``) for ``"bf16"``, nothing for ``"fp32"``."""
    if check_precision(precision) == "bf16":
        if not bf16_supported(device_type):
            warnings.warn(f"bf16 autocast on a {device_type} without native bfloat16 (on a CPU: AVX-512 bf16 or "
                          "AMX) is emulated and several times slower than fp32; use precision 'fp32' here",
                          SlowPrecisionWarning, stacklevel=2)
        return torch.autocast(device_type, dtype=torch.bfloat16)
    return contextlib.nullcontext()
