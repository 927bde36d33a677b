"""Type tests of values read from or written to the annotation JSON: whole numbers that are not
bools, lists of them, and a short ``repr`` of a bad value for error messages."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["is_int", "is_int_list", "short_repr"]


def is_int(value: Any) -> bool:
    """Whether ``value`` is a Python or NumPy integer (a bool is not)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def is_int_list(value: Any) -> bool:
    """Whether ``value`` is a list or tuple of :func:`is_int` values."""
    return isinstance(value, (list, tuple)) and all(is_int(v) for v in value)


def short_repr(value: Any, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters (ending in ``...``) for an error message."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
