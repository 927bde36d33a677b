"""Saving and loading segmentation model weights, with their config and metadata.

A weights file is a ``torch.save`` of a dict::

    {"format": "pilepick-segmenter", "version": 1,
     "config": SegmenterConfig.to_dict(), "metadata": {...JSON...},
     "state_dict": {name: tensor}}

It loads with ``torch.load(..., weights_only=True)``: no pickled code runs on loading.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import Any

import torch

from pilepick.data.coco import atomic_write_bytes
from pilepick.errors import AssetFileError, CorruptFileError, InvalidArgumentError
from pilepick.segment.config import SegmenterConfig
from pilepick.segment.model import OcclusionMaskRCNN

__all__ = ["FORMAT", "FORMAT_VERSION", "check_weights_exist", "load_weights", "save_weights"]

FORMAT = "pilepick-segmenter"
FORMAT_VERSION = 1

PathLike = str | os.PathLike[str]


def save_weights(path: PathLike, model: OcclusionMaskRCNN, config: SegmenterConfig | None = None,
                 metadata: dict[str, Any] | None = None) -> Path:
    """Atomically write ``model``'s weights, its config and ``metadata`` to ``path``.

    The file is written to a temporary file in the destination folder, then renamed over
    ``path`` (``os.replace``), so a reader never sees a half-written file.

    Args:
        path: destination file; parent folders are created.
        model: the model to save.
        config: must equal ``model.config`` when given (default: ``model.config``).
        metadata: JSON-serialisable extras (training steps, dataset, scores, ...).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.
    """
    if not isinstance(model, OcclusionMaskRCNN):
        raise InvalidArgumentError(f"model must be an OcclusionMaskRCNN, got {type(model).__name__}")
    config = model.config if config is None else config
    if config != model.config:
        raise InvalidArgumentError(
            "config differs from model.config; save the config the model was built from"
        )
    metadata = {} if metadata is None else metadata
    try:
        metadata = json.loads(json.dumps(metadata))
    except (TypeError, ValueError) as err:
        raise InvalidArgumentError(f"metadata must be JSON-serialisable: {err}") from None
    if not isinstance(metadata, dict):
        raise InvalidArgumentError(f"metadata must be a dict, got {type(metadata).__name__}")
    payload = {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "config": config.to_dict(),
        "metadata": metadata,
        "state_dict": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
    }
    path = Path(path)
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def check_weights_exist(path: PathLike) -> Path:
    """``path`` as a Path; AssetFileError saying how to get weights when it is not a file."""
    path = Path(path)
    if not path.is_file():
        raise AssetFileError(
            f"segmentation weights {str(path)!r} do not exist: train a model with "
            f"`pilepick train ...` (which writes OUT/best.pt), or put a weights file written by "
            f"pilepick.segment.save_weights at that path"
        )
    return path


def load_weights(path: PathLike) -> tuple[OcclusionMaskRCNN, SegmenterConfig, dict[str, Any]]:
    """Read a file written by :func:`save_weights`; the model is returned in eval mode on
    the CPU.

    Raises:
        AssetFileError: ``path`` does not exist.
        CorruptFileError: not a readable weights file, a different format or version, a
            bad config, or weights that do not fit the config's model.
    """
    path = check_weights_exist(path)
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many types for a bad file
        raise CorruptFileError(f"weights file {str(path)!r} cannot be read: {err}") from None
    config, metadata, state = _unpack(path, payload)
    with torch.random.fork_rng(devices=[]):  # the random init is overwritten: keep the RNG
        model = OcclusionMaskRCNN(config)
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as err:
        raise CorruptFileError(
            f"weights file {str(path)!r} does not fit its config's model: {err}"
        ) from None
    model.eval()
    return model, config, metadata


def _unpack(path: Path, payload: Any) -> tuple[SegmenterConfig, dict[str, Any], dict[str, Any]]:
    name = str(path)
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CorruptFileError(f"weights file {name!r} is not a {FORMAT!r} file")
    if payload.get("version") != FORMAT_VERSION:
        raise CorruptFileError(
            f"weights file {name!r} has version {payload.get('version')!r}, expected {FORMAT_VERSION}"
        )
    try:
        config = SegmenterConfig.from_dict(payload.get("config"))  # type: ignore[arg-type]
    except (InvalidArgumentError, TypeError) as err:
        raise CorruptFileError(f"weights file {name!r} has a bad config: {err}") from None
    metadata, state = payload.get("metadata"), payload.get("state_dict")
    if not isinstance(metadata, dict) or not isinstance(state, dict):
        raise CorruptFileError(f"weights file {name!r} lacks its metadata or state_dict")
    return config, metadata, state
