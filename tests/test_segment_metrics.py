"""Tests for pilepick.segment.metrics: PQ for instance occlusion segmentation and mask AP."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pilepick.data.records import AnnotationSet, Category, ImageRecord, InstanceRecord
from pilepick.core.errors import InvalidArgumentError
from pilepick.core.instance import Instance
from pilepick.segment.matching import mask_class_iou, match_instances
from pilepick.segment.metrics import OcclusionSegmentationEvaluator, evaluate, evaluate_annotations, instances_from_records

H, W = 10, 10


def _mask(rows: slice, cols: slice) -> np.ndarray:
    m = np.zeros((H, W), bool)
    m[rows, cols] = True
    return m


def _inst(class_id: int, vis: np.ndarray, occ: np.ndarray | None = None, score: float = 1.0
          ) -> Instance:
    return Instance(class_id, vis, np.zeros((H, W), bool) if occ is None else occ, score)


def _gt_half_occluded(class_id: int = 1) -> Instance:
    """8x8 object at the top left: rows 0-3 visible (32 px), rows 4-7 occluded (32 px)."""
    return _inst(class_id, _mask(slice(0, 4), slice(0, 8)), _mask(slice(4, 8), slice(0, 8)))


def _scene() -> tuple[list[Instance], list[Instance]]:
    gt = [_gt_half_occluded(1), _inst(2, _mask(slice(8, 10), slice(0, 10)))]
    pred = [_inst(c.class_id, c.visible, c.occluded, 0.9) for c in gt]
    return gt, pred


def test_perfect_prediction() -> None:
    gt, pred = _scene()
    result = evaluate([(gt, pred)], variant="paper").overall
    assert result.num_classes == 2 and result.num_images == 1
    assert (result.mpq, result.msq, result.mdq) == (1.0, 1.0, 1.0)
    assert result.msq_visible == result.msq_occluded == 1.0
    assert result.map == pytest.approx(1.0) and result.ap50 == pytest.approx(1.0)
    assert [c.ap for c in result.classes] == [pytest.approx(1.0)] * 2
    # class 2 has no occluded part in GT nor prediction: empty vs empty counts as IoU 1
    assert result.classes[1].sq_occluded == 1.0


def test_no_predictions_counts_classes_with_gt() -> None:
    gt, _ = _scene()
    result = evaluate([(gt, [])]).overall
    assert result.num_classes == 2
    assert [(c.tp, c.fp, c.fn) for c in result.classes] == [(0, 0, 1), (0, 0, 1)]
    assert result.mpq == result.mdq == result.msq == 0.0
    assert result.map == 0.0 and result.ap50 == 0.0


def test_all_false_positives() -> None:
    _, pred = _scene()
    result = evaluate([([], pred)]).overall
    assert result.num_classes == 2
    assert [(c.tp, c.fp, c.fn) for c in result.classes] == [(0, 1, 0), (0, 1, 0)]
    assert result.mpq == 0.0 and result.mdq == 0.0
    assert result.map == 0.0  # no GT at all: AP defined as 0


def test_empty_dataset_is_well_defined() -> None:
    for result in (OcclusionSegmentationEvaluator().compute(), evaluate([([], []), ([], [])])):
        s = result.overall
        assert s.num_classes == 0 and s.classes == ()
        assert (s.mpq, s.msq, s.mdq, s.msq_visible, s.msq_occluded) == (0.0,) * 5
        assert s.map == 0.0 and s.ap50 == 0.0
    assert evaluate([([], [])]).overall.num_images == 1


def test_skips_classes_with_neither_gt_nor_prediction() -> None:
    gt, pred = _scene()
    result = evaluate([(gt, pred[:1])]).overall  # class 2 missed, class 3 never appears
    assert [c.class_id for c in result.classes] == [1, 2]
    assert result.mpq == pytest.approx(0.5)


def test_half_overlapping_prediction_by_hand() -> None:
    gt = [_gt_half_occluded()]
    # prediction: visible rows 0-3, cols 2-9 (32 px), nothing occluded
    pred = [_inst(1, _mask(slice(0, 4), slice(2, 10)), score=0.8)]
    # visible IoU: 4*6 = 24 shared, union 32 + 32 - 24 = 40 -> 0.6 >= 0.5: matched (paper)
    # occluded IoU: GT 32 px, prediction none -> 0
    # background inside the enclosing box rows 0-7 x cols 0-9 (80 px): GT bg = cols 8-9 (16 px),
    # predicted bg = 80 - 32 = 48 px, shared = rows 4-7 x cols 8-9 = 8 px -> 8 / 56 = 1/7
    m = match_instances(gt, pred).matches[0]
    assert m.match_iou == pytest.approx(0.6)
    assert m.iou_visible == pytest.approx(0.6)
    assert m.iou_occluded == 0.0
    assert m.iou_background == pytest.approx(1 / 7)
    expected_sq = (1 / 7 + 0.6 + 0.0) / 3
    paper = evaluate([(gt, pred)]).overall
    assert paper.mpq == pytest.approx(expected_sq) and paper.mdq == 1.0
    assert paper.classes[0].sq_visible == pytest.approx(0.6)
    assert paper.classes[0].sq_background == pytest.approx(1 / 7)
    # the authors match on the amodal mask: 24 / (64 + 32 - 24) = 1/3 < 0.5 -> FP + FN
    authors = evaluate([(gt, pred)], variant="authors").overall
    assert (authors.classes[0].tp, authors.classes[0].fp, authors.classes[0].fn) == (0, 1, 1)
    assert authors.mpq == 0.0


def test_authors_variant_drops_background_term() -> None:
    gt = [_gt_half_occluded()]
    # exact visible mask, only half of the occluded part (rows 4-5)
    pred = [_inst(1, gt[0].visible, _mask(slice(4, 6), slice(0, 8)))]
    # IoU vis 1, IoU occ 16/32; box = GT box, GT bg empty, predicted bg rows 6-7 -> IoU_bg 0
    paper = evaluate([(gt, pred)], compute_ap=False).overall
    authors = evaluate([(gt, pred)], variant="authors", compute_ap=False).overall
    assert paper.mpq == pytest.approx((0.0 + 1.0 + 0.5) / 3)
    assert authors.mpq == pytest.approx((1.0 + 0.5) / 2)
    assert authors.map is None
    assert match_instances(gt, pred, variant="authors").matches[0].match_iou == pytest.approx(0.75)


def test_greedy_matching_follows_score_order() -> None:
    gt = [_inst(1, _mask(slice(0, 10), slice(0, 5)))]  # 50 px
    worse = _inst(1, _mask(slice(0, 10), slice(0, 7)), score=0.9)  # IoU 50/70
    better = _inst(1, _mask(slice(0, 10), slice(0, 5)), score=0.5)  # IoU 1
    matching = match_instances(gt, [better, worse])
    assert [(m.pred_index, m.gt_index) for m in matching.matches] == [(1, 0)]
    assert matching.false_positives == (0,)
    result = evaluate([(gt, [better, worse])]).overall
    c = result.classes[0]
    assert (c.tp, c.fp, c.fn) == (1, 1, 0)
    assert c.sq_visible == pytest.approx(50 / 70)
    # swapping the scores lets the exact prediction take the GT
    swapped = [_inst(1, better.visible, score=0.9), _inst(1, worse.visible, score=0.5)]
    assert evaluate([(gt, swapped)]).overall.classes[0].sq_visible == 1.0


def test_matching_needs_same_class() -> None:
    gt, pred = _scene()
    wrong = [_inst(2, pred[0].visible, pred[0].occluded)]
    matching = match_instances(gt[:1], wrong)
    assert matching.matches == () and matching.false_positives == (0,)


def test_accumulates_over_dataset_and_groups() -> None:
    gt, pred = _scene()
    images = [(gt[:1], pred[:1], "video_a"), (gt[:1], [], "video_b")]
    result = evaluate(images)
    # one TP and one FN for class 1: DQ = 1 / (1 + 0.5), not the mean of per-image PQs (0.5)
    assert result.overall.mpq == pytest.approx(2 / 3)
    assert result.groups["video_a"].mpq == 1.0 and result.groups["video_b"].mpq == 0.0
    assert result.group_mean is not None
    assert result.group_mean["mpq"] == pytest.approx(0.5)
    assert result.group_mean["map"] == pytest.approx(0.5)
    assert evaluate([im[:2] for im in images]).group_mean is None


def test_to_dict_and_table() -> None:
    gt, pred = _scene()
    result = evaluate([(gt, pred[:1], 1)])
    d = json.loads(json.dumps(result.to_dict()))
    assert d["num_classes"] == 2 and set(d["groups"]) == {"1"}
    for key in ("mpq", "msq", "mdq", "msq_visible", "msq_occluded", "map", "ap50"):
        assert 0.0 <= d[key] <= 1.0
    assert d["classes"][0]["pq"] == 1.0 and d["classes"][1]["fn"] == 1
    table = result.overall.table({1: "box", 2: "plate"})
    assert "box" in table and "plate" in table and "mean" in table


def test_converters_from_records_and_perceived() -> None:
    gt = _gt_half_occluded()
    record = InstanceRecord.from_amodal(1, gt.amodal, gt.visible, score=0.7)
    (inst,) = instances_from_records([record])
    assert np.array_equal(inst.occluded, gt.occluded) and inst.score == 0.7
    (gt_inst,) = instances_from_records([InstanceRecord.from_amodal(1, gt.amodal, gt.visible)])
    assert gt_inst.score == 1.0
    perceived = Instance(1, gt.visible, gt.occluded, 0.4)
    mixed = [record, perceived, gt]  # one instance type: no conversion
    assert [i.score for i in mixed] == [0.7, 0.4, 1.0]
    assert evaluate([([record], [perceived])]).overall.mpq == 1.0


def test_evaluate_annotation_sets_pairs_by_file_name() -> None:
    gt_inst = _gt_half_occluded()
    record = InstanceRecord.from_amodal(1, gt_inst.amodal, gt_inst.visible)
    cats = [Category(1, "box")]
    gt = AnnotationSet([ImageRecord("a.png", W, H, [record], extra={"video": "v1"}),
                        ImageRecord("b.png", W, H, [record], extra={"video": "v2"})], cats)
    predicted = InstanceRecord.from_amodal(1, gt_inst.amodal, gt_inst.visible, score=0.9)
    pred = AnnotationSet([ImageRecord("a.png", W, H, [predicted])], cats)  # b.png: nothing found
    result = evaluate_annotations(gt, pred, group_by="video")
    assert result.overall.mpq == pytest.approx(2 / 3)
    assert result.group_mean is not None and result.group_mean["mpq"] == pytest.approx(0.5)
    with pytest.raises(InvalidArgumentError, match="not in the GT set"):
        evaluate_annotations(gt, AnnotationSet([ImageRecord("c.png", W, H)], cats))
    with pytest.raises(InvalidArgumentError, match="no extra key"):
        evaluate_annotations(gt, pred, group_by="scene")


def test_mask_class_iou() -> None:
    empty = np.zeros((H, W), bool)
    assert mask_class_iou(empty, empty) == 1.0
    assert mask_class_iou(empty, _mask(slice(0, 1), slice(0, 1))) == 0.0


def test_invalid_inputs() -> None:
    vis = _mask(slice(0, 2), slice(0, 2))
    with pytest.raises(InvalidArgumentError, match="both visible and occluded"):
        Instance(1, vis, vis)
    with pytest.raises(InvalidArgumentError, match="class_id"):
        Instance(0, vis, ~vis)
    with pytest.raises(InvalidArgumentError, match="one shape"):
        match_instances([_inst(1, vis)], [Instance(1, np.ones((3, 3), bool),
                                                            np.zeros((3, 3), bool))])
    with pytest.raises(InvalidArgumentError, match="variant"):
        evaluate([], variant="coco")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="iou_threshold"):
        OcclusionSegmentationEvaluator(iou_threshold=0.0)
    with pytest.raises(InvalidArgumentError, match="expected an Instance"):
        match_instances([object()], [])  # type: ignore[list-item]
    ev = OcclusionSegmentationEvaluator()
    ev.add([], [], group="a")
    with pytest.raises(InvalidArgumentError, match="group"):
        ev.add([], [])


# --- the authors' variant, exactly as their evaluation code --------------------------------------


def _authors(gt: list[Instance], pred: list[Instance]):
    return evaluate([(gt, pred)], variant="authors", compute_ap=False).overall


def test_authors_perfect_prediction_scores_half_for_empty_occluded_masks() -> None:
    gt, pred = _scene()
    result = evaluate([(gt, pred)], variant="authors").overall
    # class 1 is half occluded: SQ (1 + 1) / 2; class 2 has no occluded part: (1 + 0.5) / 2
    assert [c.sq for c in result.classes] == [1.0, 0.75]
    assert result.mpq == pytest.approx(0.875) and result.mdq == 1.0
    assert result.classes[1].sq_occluded == 0.5
    assert result.voc_ap50_amodal == pytest.approx(1.0)
    assert mask_class_iou(np.zeros((2, 2), bool), np.zeros((2, 2), bool), empty=0.5) == 0.5


def test_authors_one_missed_instance_and_one_false_positive() -> None:
    gt, pred = _scene()
    missed = _authors(gt, pred[:1])  # class 2 missed: PQ 0 there, class 1 perfect
    assert [(c.tp, c.fp, c.fn) for c in missed.classes] == [(1, 0, 0), (0, 0, 1)]
    assert missed.mpq == pytest.approx(0.5)
    extra = _inst(1, _mask(slice(0, 2), slice(8, 10)), score=0.5)  # FP of class 1 elsewhere
    fp = _authors(gt, [*pred, extra])
    assert [(c.tp, c.fp, c.fn) for c in fp.classes] == [(1, 1, 0), (1, 0, 0)]
    # class 1: DQ 1 / 1.5, SQ 1; class 2: DQ 1, SQ 0.75
    assert fp.mpq == pytest.approx((2 / 3 + 0.75) / 2)


def test_authors_visible_and_occluded_swapped() -> None:
    gt = [_gt_half_occluded()]
    swapped = [_inst(1, gt[0].occluded, gt[0].visible)]  # same amodal mask: matched (IoU 1)
    result = _authors(gt, swapped)
    assert result.classes[0].tp == 1
    assert result.classes[0].sq_visible == 0.0 and result.classes[0].sq_occluded == 0.0
    assert result.mpq == 0.0
    # the paper matches on visible masks: 0 overlap -> FP + FN
    paper = evaluate([(gt, swapped)], compute_ap=False).overall
    assert (paper.classes[0].tp, paper.classes[0].fp, paper.classes[0].fn) == (0, 1, 1)


def test_authors_class_with_only_a_false_positive_is_left_out_of_the_mean() -> None:
    gt, pred = _scene()
    stray = _inst(3, _mask(slice(8, 10), slice(0, 4)), score=0.4)  # class 3 has no GT
    authors = _authors(gt, [*pred, stray])
    assert [c.class_id for c in authors.classes] == [1, 2, 3]
    assert [c.in_mean for c in authors.classes] == [True, True, False]
    assert authors.mpq == pytest.approx(0.875)  # the mean of classes 1 and 2 only
    paper = evaluate([(gt, [*pred, stray])], compute_ap=False).overall
    assert paper.mpq == pytest.approx(2 / 3)  # the paper variant counts class 3 as PQ 0
    assert all(c.in_mean for c in paper.classes)


def test_authors_class_with_only_a_missed_instance_counts_as_zero() -> None:
    gt, pred = _scene()
    result = _authors(gt, pred[1:])  # class 1 has GT and no prediction
    assert result.classes[0].in_mean and result.classes[0].pq == 0.0
    assert result.mpq == pytest.approx(0.75 / 2)


def test_authors_overlapping_amodal_masks_match_voc_style() -> None:
    # two GT of class 1 overlapping: A rows 0-7 x cols 0-5 (48 px), B rows 0-7 x cols 2-7 (48 px)
    a = _inst(1, _mask(slice(0, 8), slice(0, 6)))
    b_vis = _mask(slice(0, 8), slice(6, 8))
    b = _inst(1, b_vis, _mask(slice(0, 8), slice(2, 8)) & ~b_vis)
    # both predictions lie exactly on A: the first takes A (IoU 1); the second's best GT is A
    # too (IoU 1 > IoU with B = 32 / 64 = 0.5), already taken: the authors count an FP.
    p1 = _inst(1, a.visible, score=0.9)
    p2 = _inst(1, a.visible, score=0.8)
    authors = match_instances([a, b], [p1, p2], variant="authors")
    assert [(m.pred_index, m.gt_index) for m in authors.matches] == [(0, 0)]
    assert authors.false_positives == (1,) and authors.false_negatives == (1,)
    # a second prediction whose amodal mask is B's (IoU 1 with B, 0.5 with A) takes B
    p2_amodal = _inst(1, _mask(slice(0, 8), slice(2, 6)), _mask(slice(0, 8), slice(6, 8)), score=0.8)
    fallback = match_instances([a, b], [p1, p2_amodal], variant="authors")
    assert [(m.pred_index, m.gt_index) for m in fallback.matches] == [(0, 0), (1, 1)]


def test_paper_variant_falls_back_to_the_best_free_ground_truth() -> None:
    big = _inst(1, _mask(slice(0, 10), slice(0, 6)))  # 60 px
    small = _inst(1, _mask(slice(0, 10), slice(0, 5)))  # 50 px, IoU with big 50 / 60
    pred = [_inst(1, _mask(slice(0, 10), slice(0, 6)), score=0.9),
            _inst(1, _mask(slice(0, 10), slice(0, 6)), score=0.8)]
    paper = match_instances([big, small], pred, variant="paper")
    assert [(m.pred_index, m.gt_index) for m in paper.matches] == [(0, 0), (1, 1)]
    authors = match_instances([big, small], pred, variant="authors")
    assert [(m.pred_index, m.gt_index) for m in authors.matches] == [(0, 0)]
    assert authors.false_positives == (1,)


def test_own_boxes_background_by_hand() -> None:
    gt = [_gt_half_occluded()]  # amodal rows 0-7 x cols 0-7: its own box has no background
    pred = [_inst(1, _mask(slice(0, 4), slice(2, 10)), score=0.8)]  # a full box: no background
    # own boxes: both backgrounds empty -> IoU 1; the union box gives 1/7 (see above)
    m = match_instances(gt, pred, background="own_boxes").matches[0]
    assert m.iou_background == 1.0
    result = evaluate([(gt, pred)], background="own_boxes", compute_ap=False).overall
    assert result.mpq == pytest.approx((1.0 + 0.6 + 0.0) / 3)
    assert result.background == "own_boxes" and result.to_dict()["background"] == "own_boxes"
    # an L-shaped prediction has background inside its own box
    l_vis = _mask(slice(0, 4), slice(0, 8)) | _mask(slice(4, 8), slice(0, 2))
    m2 = match_instances(gt, [_inst(1, l_vis)], background="own_boxes").matches[0]
    assert m2.iou_background == 0.0  # GT background empty, predicted not
    with pytest.raises(InvalidArgumentError, match="background"):
        evaluate([(gt, pred)], background="gt_box")


def test_voc_amodal_ap50_by_hand() -> None:
    gt, _ = _scene()
    good = _inst(1, gt[0].visible, gt[0].occluded, score=0.9)  # amodal exact: TP
    worse = _inst(1, gt[0].visible, score=0.95)  # amodal IoU 0.5 on class 1, but higher score
    # class 1 detections by score: worse (TP: IoU 32/64 = 0.5 >= 0.5), good (best GT taken: FP)
    # -> precision 1 at recall 1: AP 1; class 2 has GT and no detection: AP 0
    result = evaluate([(gt, [worse, good])]).overall
    assert result.voc_ap50_amodal == pytest.approx(0.5)
    # an FP ranked first: precision 1/2 at recall 1 -> AP 0.5 for class 1
    fp = _inst(1, _mask(slice(8, 10), slice(8, 10)), score=0.99)
    result = evaluate([(gt[:1], [fp, good])]).overall
    assert result.voc_ap50_amodal == pytest.approx(0.5)
    assert evaluate([([], [good])]).overall.voc_ap50_amodal == 0.0
