"""A pretrained trunk: conv1 .. res5 of one weights file copied into a model whose heads start fresh.

The paper fine-tunes every model from one ImageNet-pretrained ResNet. This project's stand-in is
a trunk trained once on other objects (``assets/weights/trunk.pt``, see its model card), which
``pilepick train --init-trunk W`` copies into the model to train:

* **What is copied**: the C4 trunk (conv1 .. res4, :func:`~pilepick.segment.backbone.build_resnet_parts`'s
  ``trunk``) and res5, where both models have them. The RPN, the box head and the mask heads
  keep the model's seeded initialisation, so every model started from one trunk differs from
  the others only in what the paper compares.
* **Any variant, any classes**: the file may hold a softmax, softmax_x2, relook or stock
  ``maskrcnn`` model for any object set. The stock peer has no res5 (its box head is an MLP on
  the RoI features): it takes conv1 .. res4 alone, and a peer's file gives no res5.
* **Same trunk settings**: :data:`TRUNK_SETTINGS` must agree (the backbone, its widths, the norm
  and the input channels), else InvalidArgumentError names the settings that differ.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from pilepick.core.errors import InvalidArgumentError
from pilepick.segment.config import SegmenterConfig
from pilepick.segment.stock import StockMaskRCNN
from pilepick.segment.weights import load_weights

__all__ = ["TRUNK_PARTS", "TRUNK_SETTINGS", "load_trunk", "trunk_state"]

#: The config fields that shape the trunk: they must agree between the file and the model.
TRUNK_SETTINGS = ("backbone", "base_width", "res5_channels", "norm", "input")
#: The trunk's parts, in order: ``"c4"`` (conv1 .. res4) and ``"res5"``.
TRUNK_PARTS = ("c4", "res5")


def _part_prefixes(model: nn.Module) -> dict[str, str]:
    """``{part: state_dict prefix}`` of the trunk parts ``model`` has."""
    if isinstance(model, StockMaskRCNN):
        return {"c4": "net.backbone."}
    return {"c4": "backbone.", "res5": "roi_heads.res5."}


def trunk_state(model: nn.Module) -> dict[str, Tensor]:
    """The trunk tensors of ``model`` (parameters and buffers), named ``"<part>.<name in the
    part>"`` (e.g. ``"c4.4.0.conv1.weight"``) whatever the model class."""
    state = model.state_dict()
    out: dict[str, Tensor] = {}
    for part, prefix in _part_prefixes(model).items():
        for key, value in state.items():
            if key.startswith(prefix):
                out[f"{part}.{key[len(prefix):]}"] = value
    return out


def load_trunk(model: nn.Module, model_config: SegmenterConfig, path: Path | str) -> dict[str, Any]:
    """Copy the trunk of the weights in ``path`` into ``model`` (in place; see the module doc).

    Args:
        model: the freshly built (seeded) model to train.
        model_config: its config.
        path: a weights file (:func:`~pilepick.segment.weights.save_weights` format).

    Returns:
        The description for the run record: path, sha256, the file's variant, classes and run,
        the parts copied and the tensor count.

    Raises:
        InvalidArgumentError: trunk settings that differ, or a file that gives none of the model's
            trunk parts. AssetFileError / CorruptFileError: a missing or unreadable file.
    """
    path = Path(path)
    source, config, metadata = load_weights(path)
    differ = [k for k in TRUNK_SETTINGS if getattr(config, k) != getattr(model_config, k)]
    if differ:
        mine = {k: getattr(model_config, k) for k in differ}
        theirs = {k: getattr(config, k) for k in differ}
        raise InvalidArgumentError(f"trunk weights {str(path)!r} have {theirs}, the model to train {mine}: "
                                   f"the trunk settings {list(TRUNK_SETTINGS)} must agree")
    given = trunk_state(source)
    prefixes = _part_prefixes(model)
    own = model.state_dict()
    copied: dict[str, Tensor] = {}
    parts = []
    for part, prefix in prefixes.items():
        names = [k for k in own if k.startswith(prefix)]
        wanted = {f"{part}.{k[len(prefix):]}": k for k in names}
        if not all(w in given for w in wanted):
            continue  # e.g. res5 from a stock peer's file, which has none
        mismatched = [w for w, k in wanted.items() if given[w].shape != own[k].shape]
        if mismatched:
            raise InvalidArgumentError(f"trunk weights {str(path)!r}: {mismatched[0]} is "
                                       f"{tuple(given[mismatched[0]].shape)}, the model's "
                                       f"{tuple(own[wanted[mismatched[0]]].shape)}")
        copied.update({k: given[w] for w, k in wanted.items()})
        parts.append(part)
    if not parts:
        raise InvalidArgumentError(f"trunk weights {str(path)!r} give none of the model's trunk parts "
                                   f"{list(prefixes)}")
    with torch.no_grad():
        model.load_state_dict({**own, **copied})
    return {"weights": str(path), "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
            "variant": config.variant, "num_classes": config.num_classes, "classes": metadata.get("classes"),
            "iteration": metadata.get("iteration"), "data": metadata.get("data"),
            "parts": parts, "tensors": len(copied)}
