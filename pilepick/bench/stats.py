"""Paired differences over seeds and the verdict on a claim: the statistics of the paper's tables.

Rows of a table trained with the same seed share their initialisation, data order and flips, so
two rows are compared seed by seed: the mean of the paired differences with a two-sided 95 %
Student-t interval (:func:`paired_difference`), and a plain verdict on the paper's claim
(:func:`verdict`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.stats import t as student_t

from pilepick.core.errors import InvalidArgumentError

__all__ = ["EXPECTATIONS", "paired_difference", "verdict"]

#: What a claim expects of ``a - b``: ``"positive"`` (a beats b) or ``"on par"``.
EXPECTATIONS = ("positive", "on par")


def paired_difference(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    """``(mean, low, high)``: the mean of ``a[s] - b[s]`` over the paired seeds and its 95 %
    Student-t interval (``-inf, inf`` with one seed). InvalidArgumentError for lists of other
    lengths, none, or a non-finite value."""
    d = np.asarray(a, float) - np.asarray(b, float) if len(a) == len(b) else None
    if d is None or d.size == 0 or not np.all(np.isfinite(d)):
        raise InvalidArgumentError(f"paired_difference needs two equally long lists of finite numbers, got "
                                   f"{len(a)} and {len(b)} values")
    mean = float(d.mean())
    if d.size < 2:
        return mean, float("-inf"), float("inf")
    half = float(student_t.ppf(0.975, d.size - 1)) * float(d.std(ddof=1)) / np.sqrt(d.size)
    return mean, mean - half, mean + half


def verdict(low: float, high: float, expect: str, margin: float = 0.0) -> str:
    """The claim's verdict from the paired interval ``[low, high]`` of ``a - b``.

    ``expect="positive"``: "reproduced" when the interval lies above 0, "reversed" when below,
    else "inconclusive". ``expect="on par"``: "reproduced (on par)" when it lies within
    ``[-margin, margin]``, "differs: higher" / "differs: lower" when it excludes 0, else
    "inconclusive". One seed (an infinite interval) is always inconclusive.
    """
    if expect not in EXPECTATIONS:
        raise InvalidArgumentError(f"expect must be one of {EXPECTATIONS}, got {expect!r}")
    if not (np.isfinite(low) and np.isfinite(high)):
        return "inconclusive (one seed: no interval)"
    if expect == "on par":
        if -margin <= low and high <= margin:
            return "reproduced (on par)"
        if low > 0 or high < 0:
            return "differs: higher" if low > 0 else "differs: lower"
        return "inconclusive"
    return "reproduced" if low > 0.0 else ("reversed" if high < 0.0 else "inconclusive")
