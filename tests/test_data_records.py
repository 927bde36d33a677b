"""Tests for pilepick.data.records: the annotation files' records (the format's masks in the
visible + occluded convention)."""

from __future__ import annotations

import numpy as np

from pilepick.data.records import InstanceRecord

H, W = 24, 32


def _rect(r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
    mask = np.zeros((H, W), bool)
    mask[r0:r1, c0:c1] = True
    return mask


def _instance(amodal: np.ndarray, visible: np.ndarray, category_id: int = 1, **kwargs: object) -> InstanceRecord:
    return InstanceRecord.from_amodal(category_id, amodal, visible, **kwargs)


def test_instance_record_properties() -> None:
    inst = _instance(_rect(0, 10, 0, 10), _rect(0, 10, 0, 4))
    assert inst.occluded.sum() == 60 and inst.occluded.dtype == np.bool_
    assert inst.occlusion_ratio == 0.6
    assert _instance(np.zeros((H, W), bool), np.zeros((H, W), bool)).occlusion_ratio == 0.0
