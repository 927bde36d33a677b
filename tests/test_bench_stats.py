"""Tests for pilepick.bench.stats: paired differences over seeds and the claims' verdicts."""

from __future__ import annotations

import math

import pytest

from pilepick.bench.stats import paired_difference, verdict
from pilepick.core.errors import InvalidArgumentError


def test_paired_difference_by_hand() -> None:
    mean, low, high = paired_difference([0.30, 0.32, 0.35], [0.28, 0.29, 0.30])  # differences .02 .03 .05
    assert mean == pytest.approx(0.10 / 3)
    sd = math.sqrt(((0.02 - mean) ** 2 + (0.03 - mean) ** 2 + (0.05 - mean) ** 2) / 2)
    assert high - mean == pytest.approx(4.302653 * sd / math.sqrt(3), rel=1e-5)  # t(0.975, 2)
    assert low == pytest.approx(2 * mean - high)
    assert paired_difference([0.5], [0.4])[1:] == (-math.inf, math.inf)
    for a, b in (([0.1, 0.2], [0.1]), ([], []), ([math.nan], [0.1])):
        with pytest.raises(InvalidArgumentError, match="paired_difference"):
            paired_difference(a, b)


@pytest.mark.parametrize(("low", "high", "expect", "margin", "said"), [
    (0.01, 0.03, "positive", 0.0, "reproduced"),
    (-0.03, -0.01, "positive", 0.0, "reversed"),
    (-0.01, 0.03, "positive", 0.0, "inconclusive"),
    (-0.005, 0.008, "on par", 0.01, "reproduced (on par)"),
    (-0.02, 0.008, "on par", 0.01, "inconclusive"),
    (0.002, 0.02, "on par", 0.01, "differs: higher"),
    (-0.02, -0.002, "on par", 0.01, "differs: lower"),
    (-math.inf, math.inf, "positive", 0.0, "inconclusive (one seed: no interval)"),
])
def test_verdicts(low: float, high: float, expect: str, margin: float, said: str) -> None:
    assert verdict(low, high, expect, margin) == said


def test_an_unknown_expectation_is_refused() -> None:
    with pytest.raises(InvalidArgumentError, match="'better'"):
        verdict(0.0, 1.0, "better")
