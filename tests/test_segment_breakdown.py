"""Tests for pilepick.segment.breakdown: recall by visible fraction and the occluded-area ratio."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pilepick.segment.breakdown import VISIBLE_BINS, detection_breakdown
from pilepick.core.instance import Instance

H, W = 20, 20


def _obj(class_id: int, col0: int, visible_rows: int, score: float = 1.0,
         occluded_rows: int | None = None) -> Instance:
    """A 10-row x 4-column object at columns ``col0 .. col0 + 3``: the top ``visible_rows``
    rows visible, the next ``occluded_rows`` (default: the rest) occluded."""
    vis = np.zeros((H, W), bool)
    occ = np.zeros((H, W), bool)
    vis[0:visible_rows, col0:col0 + 4] = True
    end = 10 if occluded_rows is None else visible_rows + occluded_rows
    occ[visible_rows:end, col0:col0 + 4] = True
    return Instance(class_id, vis, occ, score)


def test_recall_by_visible_fraction_by_hand() -> None:
    # four GT with visible fractions 0.1, 0.3, 0.6 and 1.0 (one per bin), plus a second 0.3 one
    gt = [_obj(1, 0, 1), _obj(1, 4, 3), _obj(1, 8, 6), _obj(1, 12, 10), _obj(2, 16, 3)]
    # predictions: the 0.3 and the 1.0 object of class 1 exactly; nothing else
    pred = [_obj(1, 4, 3, 0.9), _obj(1, 12, 10, 0.8)]
    result = detection_breakdown([(gt, pred)])
    assert [b.label for b in result.recall_by_visible] == [label for label, _, _ in VISIBLE_BINS]
    assert [(b.num_gt, b.detected) for b in result.recall_by_visible] == [(1, 0), (2, 1), (1, 0), (1, 1)]
    assert [b.recall for b in result.recall_by_visible] == [0.0, 0.5, 0.0, 1.0]
    # matched with a true occluded area: only the 0.3 object (7 rows occluded, predicted exactly)
    assert result.occluded_ratio_count == 1
    assert result.occluded_ratio_median == result.occluded_ratio_mean == 1.0
    assert result.occluded_empty_fraction == 0.0


def test_bin_edges_are_half_open() -> None:
    gt = [_obj(1, 0, 2), _obj(1, 4, 5), _obj(1, 8, 8)]  # exactly 0.2, 0.5, 0.8 visible
    result = detection_breakdown([(gt, [])])
    assert [b.num_gt for b in result.recall_by_visible] == [0, 1, 1, 1]
    assert result.recall_by_visible[0].recall is None
    assert result.occluded_ratio_count == 0 and result.occluded_ratio_median is None


def test_occluded_area_ratio_median_and_mean() -> None:
    gt = [_obj(1, 0, 4), _obj(1, 6, 4), _obj(1, 12, 4)]  # 6 occluded rows each (24 px)
    # visible masks exact (matched); predicted occluded rows: 3 (ratio 0.5), 0 (0.0), 6 (1.0)
    pred = [_obj(1, 0, 4, 0.9, occluded_rows=3), _obj(1, 6, 4, 0.8, occluded_rows=0),
            _obj(1, 12, 4, 0.7, occluded_rows=6)]
    result = detection_breakdown([(gt, pred)])
    assert result.occluded_ratio_count == 3
    assert result.occluded_ratio_median == pytest.approx(0.5)
    assert result.occluded_ratio_mean == pytest.approx(0.5)
    assert result.occluded_empty_fraction == pytest.approx(1 / 3)
    as_json = json.loads(json.dumps(result.to_dict()))
    assert as_json["occluded_area_ratio"]["median"] == pytest.approx(0.5)
    assert as_json["recall_by_visible"][1]["recall"] == 1.0
    text = result.table()
    assert "20-50%" in text and "median 0.50" in text and "(3 of 3)" in text


def test_unmatched_or_wrong_class_predictions_do_not_count() -> None:
    gt = [_obj(1, 0, 5)]
    wrong_class = _obj(2, 0, 5)
    elsewhere = _obj(1, 10, 5)
    result = detection_breakdown([(gt, [wrong_class, elsewhere])])
    assert result.recall_by_visible[1].detected == 0 and result.occluded_ratio_count == 0


def test_wholly_hidden_objects_are_counted_apart_in_no_bin() -> None:
    gt = [_obj(1, 0, 0), _obj(1, 4, 1), _obj(2, 8, 0)]  # two with no visible pixel, one 10 % visible
    pred = [_obj(1, 0, 0, 0.9), _obj(1, 4, 1, 0.8), _obj(2, 8, 0, 0.7)]  # every one exactly
    for variant in ("paper", "authors"):
        result = detection_breakdown([(gt, pred)], variant=variant)
        assert (result.recall_by_visible[0].num_gt, result.recall_by_visible[0].detected) == (1, 1)
        assert (result.hidden_gt, result.hidden_detected) == (2, 2)
        assert "wholly hidden (ignored by the metric): 2 of 2 with a prediction on them" in result.table()
        assert result.to_dict()["wholly_hidden"] == {"num_gt": 2, "detected": 2}
    missed = detection_breakdown([(gt, pred[1:2])])
    assert (missed.hidden_gt, missed.hidden_detected) == (2, 0)
    assert "wholly hidden" not in detection_breakdown([(gt[1:2], pred[1:2])]).table()
