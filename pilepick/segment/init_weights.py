"""Starting a model from other weights: fine-tuning to other classes, widening, RGB to RGB-D.

:func:`load_init` is what ``pilepick train --init W`` does: it copies every tensor of ``W`` that
fits, resizes the class-specific layers to the new classes (seeded initialisation), widens narrower
weights (:func:`~pilepick.segment.widen.widen_state`) and gives RGB weights a zero depth column
(:func:`add_zero_depth_column`). ``--init-trunk`` (conv1 .. res5 only) is
:mod:`pilepick.segment.trunk`.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

from pilepick.core.errors import InvalidArgumentError
from pilepick.segment.config import (LOSS_SETTINGS, SAMPLING_SETTINGS, SCALE_SETTINGS, TEST_SETTINGS, WIDTH_SETTINGS,
                                     SegmenterConfig)
from pilepick.segment.model import OcclusionMaskRCNN
from pilepick.segment.weights import load_weights
from pilepick.segment.widen import widen_state

__all__ = ["add_zero_depth_column", "load_init", "load_matching_state"]


def load_init(model: OcclusionMaskRCNN, model_config: SegmenterConfig, path: Path, seed: int = 0
               ) -> dict[str, Any]:
    """Copy the weights in ``path`` into ``model``; their description for the run record: path,
    sha256, the run they came from and the class-specific tensors left at the seeded initialisation.

    The config must be the same except ``num_classes``, the loss settings (:data:`LOSS_SETTINGS`),
    the training's sampling (:data:`SAMPLING_SETTINGS`), the test-time settings (:data:`TEST_SETTINGS`)
    and the input scale (:data:`SCALE_SETTINGS`, with as many anchor sizes): fine-tuning to another
    object set resizes the class-specific layers (see :func:`load_matching_state`). RGB weights also
    start an RGB-D model (``input`` ``"rgb"`` -> ``"rgbd"``): conv1 gets a zero depth column
    (:func:`add_zero_depth_column`), so the initial model computes the RGB model's function. Weights
    an integer factor narrower (:data:`WIDTH_SETTINGS`) start the wider model the same way
    (:func:`~pilepick.segment.widen.widen_state`, its noise seeded by ``seed``)."""
    initial, config, metadata = load_weights(path)
    changed = sorted(k for k, v in model_config.to_dict().items() if config.to_dict().get(k) != v)
    allowed = {"num_classes", *LOSS_SETTINGS, *SAMPLING_SETTINGS, *TEST_SETTINGS} | (
        {"input"} if (config.input, model_config.input) == ("rgb", "rgbd") else set()) | (
        set(SCALE_SETTINGS) if len(config.anchor_sizes) == len(model_config.anchor_sizes) else set()) | set(
        WIDTH_SETTINGS)
    if set(changed) - allowed:
        raise InvalidArgumentError(
            f"initial weights {str(path)!r} differ from the model to train in {changed}; "
            "train with the same --model, --preset and overrides as they were (only the classes, the loss "
            f"settings {list(LOSS_SETTINGS)}, the sampling {list(SAMPLING_SETTINGS)}, the test-time settings "
            f"{list(TEST_SETTINGS)} and the scale {list(SCALE_SETTINGS)} with "
            f"{len(config.anchor_sizes)} anchor sizes may differ, the widths {list(WIDTH_SETTINGS)} may grow by "
            "integer factors, and RGB weights may start an --input rgbd model)")
    state = initial.state_dict()
    widened = add_zero_depth_column(model, state) if "input" in changed else None
    wider = set(changed) & set(WIDTH_SETTINGS)
    if wider and "num_classes" in changed:  # the class-specific rows would be widened, not reinitialised
        raise InvalidArgumentError(
            f"initial weights {str(path)!r} have other classes ({config.num_classes}, the model "
            f"{model_config.num_classes}) and other widths {sorted(wider)}: widen in one run (same classes), "
            "fine-tune to the new classes in another")
    if wider:
        widen_state(model, state, torch.Generator().manual_seed(seed))
    reinitialised = load_matching_state(model, state)
    described = {"weights": str(path), "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
                 "iteration": metadata.get("iteration"), "data": metadata.get("data"),
                 "train_config": metadata.get("train_config"), "num_classes": config.num_classes,
                 "reinitialised": reinitialised}
    if wider:
        described["widened_from"] = {name: config.to_dict()[name] for name in sorted(wider)}
    return described if widened is None else {**described, "zero_depth_column": widened}


def add_zero_depth_column(model: torch.nn.Module, state: dict[str, Tensor]) -> str:
    """Widen RGB weights' conv1 in ``state`` (in place) to ``model``'s RGB-D conv1: its weight
    ``(C, 3, k, k)`` gets a fourth, all-zero input channel, so the depth adds nothing until trained.
    Returns the tensor's name. ``model``'s conv1 is its only convolution with 4 input channels."""
    names = [name for name, m in model.named_modules() if isinstance(m, torch.nn.Conv2d) and m.in_channels == 4]
    if len(names) != 1:
        raise InvalidArgumentError(f"expected one RGB-D input convolution in the model, found {names}")
    key = f"{names[0]}.weight"
    weight = state.get(key)
    if weight is None or weight.ndim != 4 or weight.shape[1] != 3:
        raise InvalidArgumentError(f"initial weights have no RGB conv1 {key!r} of (C, 3, k, k) to widen, got "
                                   f"{None if weight is None else tuple(weight.shape)}")
    state[key] = torch.cat([weight, torch.zeros_like(weight[:, :1])], dim=1)
    return key


def load_matching_state(model: torch.nn.Module, state: dict[str, Tensor]) -> list[str]:
    """Copy the tensors of ``state`` whose name and shape match ``model``'s; return the names of
    the others, which keep ``model``'s (seeded) initialisation.

    With a config that differs only in ``num_classes`` those are the class-specific layers (box
    classifier and regressor, class-specific mask logits), resized to the new classes.

    Raises InvalidArgumentError when ``state`` lacks a tensor of ``model`` or has one it does not.
    """
    own = model.state_dict()
    missing, unexpected = sorted(set(own) - set(state)), sorted(set(state) - set(own))
    if missing or unexpected:
        raise InvalidArgumentError(f"initial weights do not fit the model: missing {missing[:5]}, "
                                   f"unexpected {unexpected[:5]}")
    resized = sorted(k for k, v in state.items() if v.shape != own[k].shape)
    model.load_state_dict({k: (own[k] if k in resized else v) for k, v in state.items()})
    return resized
