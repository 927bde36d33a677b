"""Saving and loading segmentation model weights, with their config and metadata.

A weights file is a ``torch.save`` of a dict::

    {"format": "pilepick-segmenter", "version": 2,
     "config": SegmenterConfig.to_dict(), "metadata": {...JSON...},
     "state_dict": {name: tensor}, "tensor_sha256": "..."}

It loads with ``torch.load(..., weights_only=True)``: no pickled code runs on loading.

* ``tensor_sha256`` (:func:`state_sha256`) is checked at load: a file whose tensors were
  changed on disk (a flipped block in the middle still unpickles) is refused, not used.
* ``metadata["classes"]`` (``{"id": name}``) and ``metadata["class_fingerprint"]``
  (:func:`~pilepick.core.classes.class_fingerprint`), when the model was saved with its classes
  (``pilepick train`` always does): what a learned perception checks against the env's catalog.
* ``save_weights(..., half=True)`` stores the floating-point tensors in float16 (half the file;
  :func:`half_copy` makes such a copy of a file): they load into the float32 model, rounded to
  float16's 11 significant bits.
* Version-1 files (no checksum) still load. A config without a field added since (``input``,
  ``depth_mean``, ``depth_std``) loads with its default: older files are RGB models.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from pilepick.core.checks import check_threshold
from pilepick.core.classes import class_fingerprint, normalise_classes
from pilepick.core.io import atomic_write_bytes
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError
from pilepick.segment.config import SegmenterConfig
from pilepick.segment.factory import SEGMENTER_TYPES, segmenter_class
from pilepick.segment.model import OcclusionMaskRCNN

__all__ = ["FORMAT", "FORMAT_VERSION", "check_weights_exist", "describe_load_error", "half_copy", "load_weights",
           "read_weights_metadata", "save_weights", "state_sha256", "weights_classes"]

FORMAT = "pilepick-segmenter"
FORMAT_VERSION = 2
#: Versions :func:`load_weights` reads (1: before the tensor checksum).
READABLE_VERSIONS = (1, 2)

PathLike = str | os.PathLike[str]


def save_weights(path: PathLike, model: OcclusionMaskRCNN, config: SegmenterConfig | None = None,
                 metadata: dict[str, Any] | None = None, *,
                 classes: Mapping[int, str] | None = None, half: bool = False) -> Path:
    """Atomically write ``model``'s weights, its config and ``metadata`` to ``path``.

    The file is written to a temporary file in the destination folder, then renamed over
    ``path`` (``os.replace``), so a reader never sees a half-written file.

    Args:
        path: destination file; parent folders are created.
        model: the model to save.
        config: must equal ``model.config`` when given (default: ``model.config``).
        metadata: JSON-serialisable extras (training steps, dataset, scores, ...).
        classes: ``{class id: name}`` of the model's labels (ids in 1..``num_classes``), stored
            as ``metadata["classes"]`` with their fingerprint.
        half: store the floating-point tensors as float16 (the checksum is of what is stored).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.
    """
    if not isinstance(model, SEGMENTER_TYPES):
        raise InvalidArgumentError(f"model must be an OcclusionMaskRCNN or a StockMaskRCNN, got {type(model).__name__}")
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
    if classes is not None:
        metadata.update(_class_metadata(classes, config.num_classes))
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    if half:
        state = {k: v.half() if v.is_floating_point() else v for k, v in state.items()}
    payload = {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "config": config.to_dict(),
        "metadata": metadata,
        "state_dict": state,
        "tensor_sha256": state_sha256(state),
    }
    path = Path(path)
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def half_copy(source: PathLike, destination: PathLike) -> Path:
    """Write ``source``'s weights to ``destination`` with float16 tensors (config, classes and
    metadata kept; ``metadata["half_of"]`` records the source's file name and sha256)."""
    source = Path(source)
    model, config, metadata = load_weights(source)  # checks that it exists and is whole
    metadata = {**metadata, "half_of": {"weights": source.name,
                                         "sha256": hashlib.sha256(source.read_bytes()).hexdigest()}}
    return save_weights(destination, model, config, metadata, half=True)


def state_sha256(state: Mapping[str, torch.Tensor]) -> str:
    """sha256 over a state dict's names, dtypes, shapes and bytes, in name order."""
    digest = hashlib.sha256()
    for name in sorted(state):
        tensor = state[name].detach().cpu().contiguous()
        digest.update(f"{name}|{tensor.dtype}|{tuple(tensor.shape)}|".encode("utf-8"))
        digest.update(tensor.reshape(-1).view(torch.uint8).numpy().tobytes())
    return digest.hexdigest()


def weights_classes(metadata: Mapping[str, Any]) -> dict[int, str] | None:
    """The ``{class id: name}`` a weights file was saved with, None for files without them."""
    classes = metadata.get("classes")
    return None if classes is None else normalise_classes(classes)


def _class_metadata(classes: Mapping[int, str], num_classes: int) -> dict[str, Any]:
    try:
        named = normalise_classes(classes)
    except (TypeError, ValueError, AttributeError):
        raise InvalidArgumentError(f"classes must map int ids to names, got {classes!r}") from None
    outside = [k for k in named if not 1 <= k <= num_classes]
    if outside:
        raise InvalidArgumentError(f"class ids {outside} are outside the model's 1..{num_classes}")
    return {"classes": {str(k): v for k, v in named.items()}, "class_fingerprint": class_fingerprint(named)}


def check_weights_exist(path: PathLike) -> Path:
    """``path`` as a Path; AssetFileError saying how to get weights when it is not a file."""
    path = Path(path)
    if not path.is_file():
        raise AssetFileError(
            f"segmentation weights {str(path)!r} do not exist: train a model with "
            f"`pilepick train ...` (which writes OUT/best.pt), or put a weights file written by "
            f"pilepick.segment.weights.save_weights at that path"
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
    payload = _read_payload(path)
    config, metadata, state = _unpack(path, payload)
    state = {k: v.float() if v.is_floating_point() else v for k, v in state.items()}  # float16 files
    with torch.random.fork_rng(devices=[]):  # the random init is overwritten: keep the RNG
        model = segmenter_class(config)(config)
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as err:
        raise CorruptFileError(
            f"weights file {str(path)!r} does not fit its config's model: {err}"
        ) from None
    model.eval()
    return model, config, metadata


def read_weights_metadata(path: PathLike) -> dict[str, Any]:
    """The metadata of a weights file (checked like :func:`load_weights`), without building the model."""
    path = check_weights_exist(path)
    _, metadata, _ = _unpack(path, _read_payload(path))
    return metadata


def _read_payload(path: Path) -> Any:
    size = path.stat().st_size
    expected = "expected a file written by pilepick.segment.weights.save_weights (pilepick train writes OUT/best.pt)"
    if size == 0:
        raise CorruptFileError(f"weights file {str(path)!r} is empty (0 bytes); {expected}")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many types for a bad file
        raise CorruptFileError(
            f"weights file {str(path)!r} ({size} bytes) is truncated or not a torch file "
            f"({describe_load_error(err)}); {expected}") from None


def describe_load_error(err: BaseException) -> str:
    """``Type: reason`` of an error of ``torch.load(..., weights_only=True)``, without torch's advice.

    torch suggests loading again with ``weights_only=False`` (or allow-listing the file's globals),
    which would run whatever code the file holds: for a file that does not load as plain tensors,
    that advice is never passed on. Only torch's reason (e.g. ``Unsupported operand 68``) is kept.
    """
    text = str(err).strip()
    if "weights_only" not in text and "safe_globals" not in text:
        return f"{type(err).__name__}: {text or 'no detail'}"
    advice = ("weights_only", "safe_globals", "Weights only load failed", "Check the documentation", "file an issue")
    kept = []
    for paragraph in text.split("\n\n"):
        for line in paragraph.splitlines():
            reason = line.split("WeightsUnpickler error:")[-1].strip()
            if reason and not any(a in reason for a in advice):
                kept.append(reason)
    reason = " ".join(kept) or "it holds something other than tensors and plain values"
    return f"{type(err).__name__}: {reason} (pilepick loads only tensors and plain values, never code)"


def _unpack(path: Path, payload: Any) -> tuple[SegmenterConfig, dict[str, Any], dict[str, Any]]:
    name = str(path)
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CorruptFileError(f"weights file {name!r} is not a {FORMAT!r} file")
    if payload.get("version") not in READABLE_VERSIONS:
        raise CorruptFileError(
            f"weights file {name!r} has version {payload.get('version')!r}, expected one of {READABLE_VERSIONS}"
        )
    try:
        config = SegmenterConfig.from_dict(payload.get("config"))  # type: ignore[arg-type]
    except (InvalidArgumentError, TypeError) as err:
        raise CorruptFileError(f"weights file {name!r} has a bad config: {err}") from None
    metadata, state = payload.get("metadata"), payload.get("state_dict")
    if not isinstance(metadata, dict) or not isinstance(state, dict):
        raise CorruptFileError(f"weights file {name!r} lacks its metadata or state_dict")
    _check_state(name, state)
    _check_metadata(name, metadata)
    if payload["version"] >= 2:
        stored = payload.get("tensor_sha256")
        actual = state_sha256(state)
        if stored != actual:
            raise CorruptFileError(
                f"weights file {name!r} is corrupt: its tensors' sha256 is {actual[:16]}..., but the file "
                f"records {str(stored)[:16]}...; the file was changed after it was written")
    return config, metadata, state


def _check_state(name: str, state: dict) -> None:
    """CorruptFileError unless the state dict maps names (text) to tensors."""
    for key, value in state.items():
        if not isinstance(key, str) or not isinstance(value, torch.Tensor):
            raise CorruptFileError(f"weights file {name!r} has a state_dict entry {str(key)[:80]!r} holding a "
                                   f"{type(value).__name__}, expected a tensor; the file was not written by "
                                   "save_weights")


def _check_metadata(name: str, metadata: dict[str, Any]) -> None:
    """CorruptFileError for a metadata field that pilepick reads but that has the wrong type:
    ``score_threshold`` (a number in [0, 1]), ``classes`` (``{"id": name}``, ids >= 1),
    ``iteration`` (a whole number), ``val`` (a mapping, its ``mpq`` a number) and ``data`` (a
    mapping, its ``image_size`` ``[width, height]`` in pixels); each may be missing or null."""
    def bad(field: str, value: Any, expected: str) -> CorruptFileError:
        return CorruptFileError(f"weights file {name!r} has metadata {field} {value!r}, expected {expected}")

    threshold = metadata.get("score_threshold")
    if threshold is not None:
        try:
            check_threshold("score_threshold", threshold)
        except InvalidArgumentError:
            raise bad("score_threshold", threshold, "a number in [0, 1] or null") from None
    classes = metadata.get("classes")
    if classes is not None and not _is_class_map(classes):
        raise bad("classes", classes, 'a mapping of class ids >= 1 to names, {"1": "soup_can", ...}')
    iteration = metadata.get("iteration")
    if iteration is not None and (isinstance(iteration, bool) or not isinstance(iteration, int)):
        raise bad("iteration", iteration, "a whole number or null")
    for field in ("val", "data"):
        value = metadata.get(field)
        if value is not None and not isinstance(value, dict):
            raise bad(field, value, "a mapping or null")
    mpq = (metadata.get("val") or {}).get("mpq")
    if mpq is not None and (isinstance(mpq, bool) or not isinstance(mpq, (int, float))):
        raise bad("val.mpq", mpq, "a number or null")
    size = (metadata.get("data") or {}).get("image_size")
    if size is not None and not (isinstance(size, list) and len(size) == 2
                                 and all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in size)):
        raise bad("data.image_size", size, "[width, height] in pixels or null")


def _is_class_map(classes: Any) -> bool:
    """Whether ``classes`` maps ids (whole numbers >= 1, or their text) to names (text)."""
    if not isinstance(classes, dict):
        return False
    for key, value in classes.items():
        if not isinstance(value, str) or isinstance(key, bool):
            return False
        try:
            if int(key) < 1 or str(int(key)) != str(key).strip():
                return False
        except (TypeError, ValueError):
            return False
    return True
