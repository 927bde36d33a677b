"""The paper variant's PQ terms, by hand (pilepick.segment.metrics): the false-positive and
false-negative weights in DQ, the occluded SQ from the occluded IoU, and a matching IoU of
exactly 0.5 (a match)."""

from __future__ import annotations

import numpy as np
import pytest

from pilepick.core.instance import Instance
from pilepick.segment.matching import match_instances
from pilepick.segment.metrics import evaluate

H, W = 20, 20


def _mask(rows: slice, cols: slice) -> np.ndarray:
    m = np.zeros((H, W), bool)
    m[rows, cols] = True
    return m


def _inst(class_id: int, vis: np.ndarray, occ: np.ndarray | None = None, score: float = 1.0) -> Instance:
    return Instance(class_id, vis, np.zeros((H, W), bool) if occ is None else occ, score)


def _paper(images):
    return evaluate(images, variant="paper", compute_ap=False).overall


def test_dq_weighs_false_positives_and_false_negatives_by_one_half():
    gt = [_inst(1, _mask(slice(0, 5), slice(0, 5)))]
    hit = _inst(1, _mask(slice(0, 5), slice(0, 5)), score=0.9)
    stray = _inst(1, _mask(slice(10, 15), slice(10, 15)), score=0.8)
    one_fp = _paper([(gt, [hit, stray])]).classes[0]
    assert (one_fp.tp, one_fp.fp, one_fp.fn) == (1, 1, 0)
    assert one_fp.dq == pytest.approx(1 / 1.5) and one_fp.pq == pytest.approx(1 / 1.5)
    two_fp = _paper([(gt, [hit, stray, _inst(1, _mask(slice(15, 20), slice(0, 5)), score=0.7)])]).classes[0]
    assert two_fp.dq == pytest.approx(1 / 2)
    missed = [_inst(1, _mask(slice(10, 15), slice(10, 15)))]
    one_fn = _paper([(gt + missed, [hit])]).classes[0]
    assert (one_fn.tp, one_fn.fp, one_fn.fn) == (1, 0, 1)
    assert one_fn.dq == pytest.approx(1 / 1.5)
    both = _paper([(gt + missed, [hit, _inst(1, _mask(slice(15, 20), slice(15, 20)), score=0.1)])]).classes[0]
    assert both.dq == pytest.approx(1 / 2)  # 1 / (1 + 1/2 + 1/2)


def test_occluded_sq_comes_from_the_occluded_masks():
    """GT: visible rows 0-9 x cols 0-9, occluded cols 10-19. Prediction: the same visible mask,
    occluded cols 10-14: IoU visible 1, occluded 50 / 100 = 0.5; background inside the union box
    (rows 0-9 x cols 0-19): GT has none, the prediction 50 px -> IoU 0."""
    gt = [_inst(1, _mask(slice(0, 10), slice(0, 10)), _mask(slice(0, 10), slice(10, 20)))]
    pred = [_inst(1, _mask(slice(0, 10), slice(0, 10)), _mask(slice(0, 10), slice(10, 15)), 0.9)]
    m = match_instances(gt, pred, variant="paper").matches[0]
    assert (m.iou_visible, m.iou_occluded, m.iou_background) == (1.0, 0.5, 0.0)
    c = _paper([(gt, pred)]).classes[0]
    assert c.sq_visible == 1.0 and c.sq_occluded == pytest.approx(0.5)
    assert c.sq == pytest.approx((0.0 + 1.0 + 0.5) / 3) and c.dq == 1.0
    # the other way round: occluded exact, visible half
    pred = [_inst(1, _mask(slice(0, 10), slice(0, 5)), _mask(slice(0, 10), slice(10, 20)), 0.9)]
    c = _paper([(gt, pred)]).classes[0]
    assert c.sq_visible == pytest.approx(0.5) and c.sq_occluded == 1.0
    s = _paper([(gt, pred)])
    assert s.msq_occluded == 1.0 and s.msq_visible == pytest.approx(0.5)


def test_a_matching_iou_of_exactly_one_half_matches():
    gt = [_inst(1, _mask(slice(0, 10), slice(0, 10)))]  # 100 px
    half = [_inst(1, _mask(slice(0, 5), slice(0, 10)), score=0.9)]  # 50 px inside: IoU 50/100
    m = match_instances(gt, half, variant="paper")
    assert len(m.matches) == 1 and m.matches[0].match_iou == 0.5
    assert m.false_positives == () and m.false_negatives == ()
    below = [_inst(1, _mask(slice(0, 7), slice(0, 7)), score=0.9)]  # 49 px inside: IoU 0.49
    m = match_instances(gt, below, variant="paper")
    assert m.matches == () and m.false_positives == (0,) and m.false_negatives == (0,)
    c = _paper([(gt, half)]).classes[0]
    assert (c.tp, c.fp, c.fn) == (1, 0, 0)
    # a stricter threshold refuses the same pair
    assert match_instances(gt, half, variant="paper", iou_threshold=0.6).matches == ()


def test_the_table_shows_each_class_in_percent_under_its_column():
    """Columns found by header name (so added columns do not break it); values from the
    one-false-positive case above: PQ = DQ = 66.7 %, SQ 100 %, no AP computed."""
    gt = [_inst(1, _mask(slice(0, 5), slice(0, 5)))]
    pred = [_inst(1, _mask(slice(0, 5), slice(0, 5)), score=0.9), _inst(1, _mask(slice(10, 15), slice(10, 15)), score=0.8)]
    lines = _paper([(gt, pred)]).table({1: "hand weight"}).splitlines()
    header = lines[0].split()
    assert header[:1] == ["class"] and set("PQ SQ DQ SQvis SQocc AP TP FP FN".split()) <= set(header)
    assert set(lines[1]) == {"-"} and len(lines[1]) == len(lines[0])
    row = lines[2]
    assert row.startswith("hand weight ")
    values = dict(zip(header[1:], row[len("hand weight"):].split()))
    assert (values["PQ"], values["SQ"], values["DQ"], values["SQvis"], values["SQocc"]) == \
        ("66.7", "100.0", "66.7", "100.0", "100.0")
    assert (values["AP"], values["TP"], values["FP"], values["FN"]) == ("-", "1", "1", "0")
    mean = lines[-1].split()
    assert mean[0] == "mean" and mean[1:4] == ["66.7", "100.0", "66.7"]
    assert _paper([(gt, pred)]).table().splitlines()[2].split()[0] == "1"  # no name: the class id


def test_sq_terms_are_means_over_the_true_positives_and_zero_without_any():
    """Class 1: two TPs away from the image corner, one exact (every IoU 1; the union box has no
    background, empty vs empty: 1), one with occluded IoU 10 / 25 and background IoU 0 (its union
    box rows 10-14 x cols 10-19: GT none, prediction 15 px). Class 2: one missed GT."""
    gt = [_inst(1, _mask(slice(2, 7), slice(3, 8)), _mask(slice(2, 7), slice(8, 13))),
          _inst(1, _mask(slice(10, 15), slice(10, 15)), _mask(slice(10, 15), slice(15, 20))),
          _inst(2, _mask(slice(16, 20), slice(0, 4)))]
    pred = [_inst(1, _mask(slice(2, 7), slice(3, 8)), _mask(slice(2, 7), slice(8, 13)), 0.9),
            _inst(1, _mask(slice(10, 15), slice(10, 15)), _mask(slice(10, 15), slice(15, 17)), 0.8)]
    s = _paper([(gt, pred)])
    one, two = s.classes
    assert (one.tp, one.fp, one.fn) == (2, 0, 0)
    assert one.sq == pytest.approx((1.0 + (0.0 + 1.0 + 0.4) / 3) / 2)
    assert (one.sq_visible, one.sq_occluded, one.sq_background) == (1.0, pytest.approx(0.7), 0.5)
    assert (two.tp, two.fp, two.fn) == (0, 0, 1)
    assert (two.pq, two.sq, two.dq, two.sq_visible, two.sq_occluded, two.sq_background) == (0.0,) * 6
    assert s.msq == pytest.approx(one.sq / 2) and s.msq_occluded == pytest.approx(0.35)
