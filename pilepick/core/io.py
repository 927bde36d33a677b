"""File I/O shared by every layer: the one atomic writer, and RGB, depth and mask image files.

Every file pilepick writes goes through :func:`atomic_write_bytes`: the data goes to a temporary
file in the destination folder, which then replaces the destination, so a reader sees either the
old file or the complete new one. Images are PNG: RGB as 8-bit, depth as 16-bit millimetres
(0 = no depth), masks as 8-bit grey (0 / 255).
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import select
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pilepick.core.checks import describe as _describe
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError

__all__ = ["MAX_DEPTH_M", "SIGPIPE_STATUS", "atomic_write_bytes", "read_depth", "read_mask", "read_rgb",
           "stdout_closed", "write_depth", "write_mask", "write_rgb"]

PathLike = str | os.PathLike[str]

#: Largest depth a 16-bit millimetre PNG can hold, in metres.
MAX_DEPTH_M = 65.535

#: Exit status of a command whose reader closed its stdout (128 + SIGPIPE, as a shell reports it).
SIGPIPE_STATUS = 141


def write_rgb(path: PathLike, rgb: np.ndarray) -> None:
    """Atomically write an RGB image as PNG.

    Args:
        path: destination, must end in ``.png``; parent folders are created.
        rgb: ``(H, W, 3) uint8`` in RGB channel order.
    """
    path = _png_path(path)
    is_rgb = isinstance(rgb, np.ndarray) and rgb.ndim == 3 and rgb.shape[2] == 3
    if not is_rgb or rgb.dtype != np.uint8:
        raise InvalidArgumentError(f"rgb must be an (H, W, 3) uint8 array, got {_describe(rgb)}")
    atomic_write_bytes(path, _encode_png(path, np.ascontiguousarray(rgb[..., ::-1])))


def read_rgb(path: PathLike) -> np.ndarray:
    """Read an 8-bit image as ``(H, W, 3) uint8`` RGB (grey is replicated, alpha dropped).

    Raises:
        AssetFileError: the file does not exist.
        CorruptFileError: not a decodable 8-bit image.
    """
    image = _read_image(Path(path))
    if image.dtype != np.uint8:
        raise CorruptFileError(f"image {str(path)!r} is {image.dtype}, expected 8-bit RGB")
    if image.ndim == 2:
        return np.repeat(image[:, :, None], 3, axis=2)
    if image.shape[2] == 4:
        image = image[:, :, :3]
    elif image.shape[2] != 3:
        raise CorruptFileError(f"image {str(path)!r} has {image.shape[2]} channels, expected 3")
    return np.ascontiguousarray(image[:, :, ::-1])


def write_depth(path: PathLike, depth: np.ndarray) -> None:
    """Atomically write a depth map as a 16-bit PNG in millimetres.

    Depths are rounded to the nearest millimetre, so values below 0.5 mm become 0.
    0 means "no depth": NaN and +inf are stored as 0 as well, as depth sensors do.

    Args:
        path: destination, must end in ``.png``; parent folders are created.
        depth: ``(H, W)`` floating-point depth in metres, in ``[0, 65.535]`` or NaN/+inf.

    Raises:
        InvalidArgumentError: wrong shape or dtype, a negative value (or -inf), or a
            value that rounds above 65535 mm.
    """
    path = _png_path(path)
    is_2d = isinstance(depth, np.ndarray) and depth.ndim == 2
    if not is_2d or not np.issubdtype(depth.dtype, np.floating):
        raise InvalidArgumentError(
            f"depth must be an (H, W) float array in metres, got {_describe(depth)}"
        )
    metres = depth.astype(np.float64)
    metres[np.isnan(metres) | np.isposinf(metres)] = 0.0
    if metres.size and metres.min() < 0:
        raise InvalidArgumentError(f"depth must be >= 0 m, got a minimum of {metres.min()} m")
    millimetres = np.rint(metres * 1000.0)
    if millimetres.size and millimetres.max() > 65535:
        raise InvalidArgumentError(
            f"depth must be <= {MAX_DEPTH_M} m to fit a 16-bit millimetre PNG, "
            f"got a maximum of {metres.max()} m"
        )
    atomic_write_bytes(path, _encode_png(path, millimetres.astype(np.uint16)))


def read_depth(path: PathLike) -> np.ndarray:
    """Read a 16-bit millimetre depth PNG as ``(H, W) float32`` metres (0 = no depth).

    Raises:
        AssetFileError: the file does not exist.
        CorruptFileError: not a decodable single-channel 16-bit image.
    """
    image = _read_image(Path(path))
    if image.dtype != np.uint16 or image.ndim != 2:
        channels = 1 if image.ndim == 2 else image.shape[2]
        raise CorruptFileError(
            f"depth image {str(path)!r} is {image.dtype} with {channels} channel(s), "
            "expected a single-channel 16-bit PNG"
        )
    return image.astype(np.float32) / np.float32(1000.0)


def _png_path(path: PathLike) -> Path:
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InvalidArgumentError(f"image path {str(path)!r} must end in '.png'")
    return path


def _encode_png(path: Path, image: np.ndarray) -> bytes:
    ok, buffer = cv2.imencode(".png", image)
    if not ok:
        raise InvalidArgumentError(f"could not encode {str(path)!r} as PNG")
    return buffer.tobytes()


def _read_image(path: Path, kind: str = "image") -> np.ndarray:
    if not path.is_file():
        raise AssetFileError(f"{kind} file {str(path)!r} does not exist (or is not a file)")
    data = np.frombuffer(path.read_bytes(), dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise CorruptFileError(f"{kind} file {str(path)!r} cannot be decoded")
    return image


def read_json(path: Path, label: str, expected: type, expected_text: str) -> Any:
    """The JSON value in ``path``, which must be an ``expected`` (``dict`` or ``list``).

    Raises CorruptFileError starting with ``label`` (e.g. ``"catalog file /x/catalog.json"``) for
    bytes that are not JSON text, and saying ``expected_text`` for a value of another type.
    """
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CorruptFileError(f"{label} is not valid JSON: {exc}") from None
    if not isinstance(data, expected):
        raise CorruptFileError(f"{label}: expected {expected_text}, got {type(data).__name__}")
    return data


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to a temporary file next to ``path``, then rename it over ``path``.

    The one atomic writer of the project: a file is either the old one or the complete new one.
    An OS error that names no file (a full disk fails the write, not the open) is given ``path``.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        # os.open with mode 0o666 lets the umask pick the final permissions.
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.errno is not None and exc.filename is None:
            exc.filename = str(path)
        raise


def write_mask(path: Path | str, mask: np.ndarray) -> None:
    """Atomically write a (H, W) bool mask as a grey PNG (0 / 255)."""
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise InvalidArgumentError(f"mask must be (H, W), got shape {mask.shape}")
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InvalidArgumentError(f"mask path {str(path)!r} must end in '.png'")
    atomic_write_bytes(path, _encode_png(path, np.where(mask != 0, 255, 0).astype(np.uint8)))


def read_mask(path: Path | str) -> np.ndarray:
    """Read a mask PNG as (H, W) bool (pixels >= 128 are foreground).

    Raises:
        AssetFileError: the file does not exist.
        CorruptFileError: not a decodable single-channel 8-bit image.
    """
    path = Path(path)
    image = _read_image(path, "mask")
    if image.ndim != 2 or image.dtype != np.uint8:
        raise CorruptFileError(f"mask file {str(path)!r} is {image.dtype} with shape {image.shape}, "
                               "expected a single-channel 8-bit PNG")
    return image >= 128


def stdout_closed() -> bool:
    """Whether stdout's reader has gone (``pilepick ... | head`` after ``head`` exits); if so, stdout is
    pointed at ``os.devnull`` first, so the flush at exit cannot raise again.

    Call it on a ``BrokenPipeError`` to tell a closed stdout, which ends the program quietly with
    :data:`SIGPIPE_STATUS` as a C tool killed by SIGPIPE does, from a broken pipe of its own (a
    worker's), which is an error. Linux marks the write end of a pipe without a reader POLLERR.
    """
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, ValueError, OSError):  # no stdout, or not a file (pytest's capture)
        return False
    if not hasattr(select, "poll"):  # not on this platform: the error stays an error
        return False
    poller = select.poll()
    poller.register(fd, select.POLLOUT)
    if not any(events & select.POLLERR for _, events in poller.poll(0)):
        return False
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)
    return True
