"""Argument checks shared by every layer: thresholds, counts, binary masks, image file suffixes.

Each check raises :class:`~pilepick.core.errors.InvalidArgumentError` whose message names the
argument, the bad value and what was expected.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pilepick.core.errors import InvalidArgumentError

__all__ = ["IMAGE_SUFFIXES", "as_binary_mask", "check_bool", "check_finite", "check_positive_int", "check_threshold",
           "describe"]

#: File suffixes (lower case) of the image files pilepick reads with OpenCV: photos, textures.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")

_SHAPES = {2: "(H, W)", 3: "(N, H, W)"}


def describe(value: Any) -> str:
    """A short description of ``value`` for error messages: shape and dtype of an array, else its type."""
    if isinstance(value, np.ndarray):
        return f"shape {value.shape} dtype {value.dtype}"
    return type(value).__name__


def check_threshold(name: str, value: float) -> float:
    """``value`` as a float, or InvalidArgumentError naming ``name`` unless it is a number in [0, 1]."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidArgumentError(f"{name} must be a number in [0, 1], got {value!r}")
    value = float(value)
    if not 0.0 <= value <= 1.0:  # also rejects NaN
        raise InvalidArgumentError(f"{name} must be in [0, 1], got {value}")
    return value


def check_finite(name: str, value: Any) -> float:
    """``value`` as a float, or InvalidArgumentError naming ``name`` unless it is a finite number (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value):
        raise InvalidArgumentError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def check_positive_int(name: str, value: Any) -> None:
    """Raise InvalidArgumentError naming ``name`` unless ``value`` is an int >= 1 (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InvalidArgumentError(f"{name} must be an int >= 1, got {value!r}")


def check_bool(name: str, value: Any) -> bool:
    """``value`` if it is True or False, else InvalidArgumentError naming ``name`` (1, "yes" are refused)."""
    if not isinstance(value, bool):
        raise InvalidArgumentError(f"{name} must be True or False, got {value!r}")
    return value


def as_binary_mask(name: str, mask: Any, *, ndim: int = 2, allow_float: bool = False) -> np.ndarray:
    """Validate binary masks and return them as a C-contiguous bool array of the same shape.

    The one binary-mask check of the project.

    Args:
        name: the argument's name, for the error message.
        mask: an array (or nested list / tuple) of bool or integer 0/1 values, or float 0.0/1.0
            values when ``allow_float``.
        ndim: 2 for one ``(H, W)`` mask, 3 for a stack of ``(N, H, W)`` masks.
        allow_float: also accept floating-point arrays holding only 0.0 and 1.0.

    Raises:
        InvalidArgumentError: wrong number of dimensions, a dtype that is not allowed, or a value
            other than 0 and 1; the message names ``name`` and the bad shape, dtype or value.
    """
    if not isinstance(mask, np.ndarray) and (isinstance(mask, (list, tuple)) or hasattr(mask, "__array__")):
        mask = np.asarray(mask)
    if not isinstance(mask, np.ndarray) or mask.ndim != ndim:
        raise InvalidArgumentError(f"{name} must be an {_SHAPES.get(ndim, f'{ndim}-d')} array, got {describe(mask)}")
    if mask.dtype == np.bool_:
        return np.ascontiguousarray(mask)
    numeric = np.issubdtype(mask.dtype, np.integer) or (allow_float and np.issubdtype(mask.dtype, np.floating))
    if not numeric:
        allowed = "integer or float 0/1" if allow_float else "integer 0/1"
        raise InvalidArgumentError(f"{name} must be bool (or {allowed}), got dtype {mask.dtype}")
    if mask.size and not bool(np.all((mask == 0) | (mask == 1))):
        bad = mask[(mask != 0) & (mask != 1)].flat[0]
        raise InvalidArgumentError(f"{name} must contain only 0 and 1, found value {bad} (dtype {mask.dtype})")
    return np.ascontiguousarray(mask != 0)
