"""One optimisation step and the SGD setup, for training loops and tests.

The authors' schedule (the settings of their training code): momentum SGD 0.9, weight decay
1e-4, lr 0.00125 per image, lr x0.1 at 2/3 and 8/9 of training, from an ImageNet backbone.
Training from scratch on the CPU (trial runs on the 2-core development machine), lr 0.02, a
100-iteration linear warm-up and gradient clipping at norm 10 worked; those are the defaults here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from pilepick.core.errors import InvalidArgumentError
from pilepick.segment.model import OcclusionMaskRCNN
from pilepick.segment.precision import autocast

__all__ = ["SGDConfig", "make_sgd", "train_step", "warmup_factor"]



@dataclass(frozen=True)
class SGDConfig:
    """Momentum SGD with linear warm-up and gradient clipping.

    Attributes:
        lr: peak learning rate.
        momentum, weight_decay: authors' values 0.9 and 1e-4.
        warmup_iters: iterations of linear warm-up from ``lr / warmup_iters`` to ``lr``.
        clip_norm: global gradient-norm clip; None for no clipping.
    """

    lr: float = 0.02
    momentum: float = 0.9
    weight_decay: float = 1e-4
    warmup_iters: int = 100
    clip_norm: float | None = 10.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lr) and self.lr > 0):
            raise InvalidArgumentError(f"lr must be > 0, got {self.lr}")
        if self.warmup_iters < 0:
            raise InvalidArgumentError(f"warmup_iters must be >= 0, got {self.warmup_iters}")
        if self.clip_norm is not None and not self.clip_norm > 0:
            raise InvalidArgumentError(f"clip_norm must be > 0 or None, got {self.clip_norm}")


def make_sgd(model: OcclusionMaskRCNN, config: SGDConfig = SGDConfig()) -> torch.optim.SGD:
    """SGD over every parameter of ``model`` (lr set per step by :func:`train_step`)."""
    return torch.optim.SGD(model.parameters(), lr=config.lr, momentum=config.momentum,
                           weight_decay=config.weight_decay)


def warmup_factor(iteration: int, warmup_iters: int) -> float:
    """Linear warm-up factor in (0, 1] at 0-based ``iteration``."""
    if warmup_iters <= 0 or iteration >= warmup_iters:
        return 1.0
    return (iteration + 1) / warmup_iters


def train_step(model: OcclusionMaskRCNN, optimizer: torch.optim.Optimizer,
               images: list[Tensor], targets: list[dict[str, Tensor]], *,
               lr: float | None = None, clip_norm: float | None = 10.0,
               precision: str = "fp32") -> dict[str, float]:
    """Forward, backward and one optimizer step in train mode.

    Args:
        lr: when given, set as every parameter group's learning rate first.
        clip_norm: global gradient-norm clip; None for none.
        precision: ``"fp32"`` or ``"bf16"`` (autocast around the forward pass only; see
            :data:`~pilepick.segment.precision.PRECISIONS`).

    Returns:
        The loss terms and their sum (``"loss"``) as floats.
    """
    model.train()
    if lr is not None:
        for group in optimizer.param_groups:
            group["lr"] = lr
    with autocast(precision, images[0].device.type):
        losses = model(images, targets)
    assert isinstance(losses, dict)
    total = torch.stack([v.float() for v in losses.values()]).sum()
    if not torch.isfinite(total):
        raise InvalidArgumentError(
            f"non-finite loss {float(total)}: {({k: float(v) for k, v in losses.items()})}"
        )
    optimizer.zero_grad(set_to_none=True)
    total.backward()
    if clip_norm is not None:
        torch.nn.utils.clip_grad_norm_(model.parameters(), clip_norm)
    optimizer.step()
    out = {k: float(v.detach()) for k, v in losses.items()}
    out["loss"] = float(total.detach())
    return out
