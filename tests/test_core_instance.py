"""Tests for pilepick.core.instance: the one validated instance type."""

from __future__ import annotations

import numpy as np
import pytest

from pilepick.core.instance import Instance
from pilepick.core.errors import InvalidArgumentError


def _masks() -> tuple[np.ndarray, np.ndarray]:
    visible = np.zeros((4, 6), bool)
    occluded = np.zeros((4, 6), bool)
    visible[0:2, 0:3] = True
    occluded[2:4, 0:3] = True
    return visible, occluded


def test_amodal_and_ratio_are_derived() -> None:
    visible, occluded = _masks()
    inst = Instance(3, visible.astype(np.uint8), occluded, score=0.5)
    assert inst.class_id == 3 and inst.score == 0.5 and inst.shape == (4, 6)
    assert inst.visible.dtype == np.bool_ and np.array_equal(inst.visible, visible)
    assert np.array_equal(inst.amodal, visible | occluded)
    assert inst.occlusion_ratio == pytest.approx(0.5)
    assert Instance(1, np.zeros((2, 2), bool), np.zeros((2, 2), bool)).occlusion_ratio == 0.0


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (dict(class_id=0), "class_id must be >= 1, got 0"),
        (dict(class_id=True), "class_id must be an int"),
        (dict(score=float("nan")), "score must be finite"),
        (dict(visible=np.zeros((4, 5), bool)), r"\(4, 5\) and occluded \(4, 6\)"),
        (dict(visible=np.zeros((4, 6), np.float32)), "visible must be bool.*float32"),
        (dict(occluded=np.full((4, 6), 2, np.uint8)), "occluded must contain only 0 and 1, found value 2"),
        (dict(occluded=np.ones((4, 6), bool)), "6 pixels are both visible and occluded"),
    ],
)
def test_rejects_bad_instances(change: dict, match: str) -> None:
    visible, occluded = _masks()
    args = dict(class_id=1, visible=visible, occluded=occluded, score=1.0) | change
    with pytest.raises(InvalidArgumentError, match=match):
        Instance(**args)
