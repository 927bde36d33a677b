"""The mask codec of the annotation files: pycocotools compressed RLE (``counts`` as a str), encoded
with pycocotools and decoded here with every run length validated, so a malformed RLE raises
instead of giving garbage."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from pycocotools import mask as mask_utils

from pilepick.core.checks import as_binary_mask
from pilepick.core.errors import InvalidArgumentError
from pilepick.data.json_values import is_int_list, short_repr

__all__ = ["decode_rle", "encode_rle"]


def encode_rle(mask: np.ndarray) -> dict[str, Any]:
    """Encode a mask as pycocotools compressed RLE, ready for JSON.

    Args:
        mask: ``(H, W)`` bool (or integer 0/1) mask.

    Returns:
        ``{"size": [H, W], "counts": str}``.
    """
    binary = as_binary_mask("mask", mask)
    rle = mask_utils.encode(np.asfortranarray(binary, dtype=np.uint8))
    height, width = (int(v) for v in rle["size"])
    return {"size": [height, width], "counts": rle["counts"].decode("ascii")}


def decode_rle(rle: Mapping[str, Any], height: int, width: int) -> np.ndarray:
    """Decode a COCO RLE (compressed ``str``/``bytes`` counts or a list of run lengths).

    The run lengths are validated (non-negative, summing to ``height * width``)
    before decoding, so a malformed RLE raises instead of giving garbage.

    Returns:
        ``(height, width) bool`` mask.

    Raises:
        InvalidArgumentError: not an RLE dict, ``size`` differs from
            ``[height, width]``, or malformed ``counts``.
    """
    if not isinstance(rle, Mapping) or "counts" not in rle or "size" not in rle:
        raise InvalidArgumentError(
            f"expected an RLE dict with 'size' and 'counts', got {short_repr(rle)}"
        )
    size = rle["size"]
    if not is_int_list(size) or list(size) != [height, width]:
        raise InvalidArgumentError(f"RLE size is {size!r}, expected [{height}, {width}]")
    counts = rle["counts"]
    if isinstance(counts, bytes):
        counts = counts.decode("ascii", errors="replace")
    if isinstance(counts, str):
        runs = _parse_compressed_counts(counts)
    elif is_int_list(counts):
        runs = np.asarray(counts, dtype=np.int64).reshape(-1)
    else:
        raise InvalidArgumentError(
            f"RLE counts must be a str or a list of ints, got {type(counts).__name__}"
        )
    if runs.size and runs.min() < 0:
        raise InvalidArgumentError(f"RLE has a negative run length {int(runs.min())}")
    if int(runs.sum()) != height * width:
        raise InvalidArgumentError(
            f"RLE run lengths sum to {int(runs.sum())}, expected {height} * {width} = "
            f"{height * width}"
        )
    values = np.arange(runs.size) % 2 == 1  # runs alternate 0, 1, 0, ... starting with 0
    column_major = np.repeat(values, runs)
    return np.ascontiguousarray(column_major.reshape(width, height).T)


def _parse_compressed_counts(counts: str) -> np.ndarray:
    """Run lengths of a pycocotools compressed RLE string, as ``(K,) int64``.

    Each number is stored as little-endian 5-bit groups in characters offset by
    48; bit 0x20 marks a continuation, bit 0x10 of the last group is the sign.
    From the fourth number on, each is stored as a difference from the number
    two places before it.
    """
    if not counts:
        return np.zeros(0, dtype=np.int64)
    try:
        chars = np.frombuffer(counts.encode("ascii"), dtype=np.uint8).astype(np.int64) - 48
    except UnicodeEncodeError:
        raise InvalidArgumentError("RLE counts contain non-ASCII characters") from None
    if chars.min() < 0 or chars.max() > 63:
        raise InvalidArgumentError(
            f"RLE counts contain characters outside '0'..'o': {short_repr(counts)}"
        )
    more = (chars & 0x20) != 0
    if more[-1]:
        raise InvalidArgumentError(f"RLE counts end in the middle of a number: {counts[-20:]!r}")
    is_start = np.concatenate(([True], ~more[:-1]))
    starts = np.flatnonzero(is_start)
    group = np.cumsum(is_start) - 1
    shift = 5 * (np.arange(chars.size) - starts[group])
    if shift.max() > 55:  # more than 12 groups would overflow int64
        raise InvalidArgumentError("RLE counts contain a number too large to be a run length")
    numbers = np.add.reduceat((chars & 0x1F) << shift, starts)
    ends = np.flatnonzero(~more)
    negative = (chars[ends] & 0x10) != 0
    numbers[negative] -= np.left_shift(1, shift[ends][negative] + 5)
    runs = numbers.copy()
    runs[1::2] = np.cumsum(numbers[1::2])
    runs[2::2] = np.cumsum(numbers[2::2])
    return runs
