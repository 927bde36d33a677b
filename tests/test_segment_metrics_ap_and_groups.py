"""pilepick.segment.metrics by hand: the visible-mask COCO AP and the amodal VOC AP50 on tiny
cases (101-point and all-point interpolation worked out on paper), the evaluator's grouping,
``evaluate_annotations``' pairing and error paths, and the argument checks."""

from __future__ import annotations

import numpy as np
import pytest

from pilepick.data.records import AnnotationSet, Category, ImageRecord, InstanceRecord
from pilepick.core.errors import InvalidArgumentError
from pilepick.core.instance import Instance
from pilepick.segment.matching import mask_class_iou, match_instances
from pilepick.segment.metrics import OcclusionSegmentationEvaluator, evaluate, evaluate_annotations

H, W = 20, 20


def _mask(rows: slice, cols: slice) -> np.ndarray:
    m = np.zeros((H, W), bool)
    m[rows, cols] = True
    return m


def _inst(class_id: int, vis: np.ndarray, occ: np.ndarray | None = None, score: float | None = 1.0
          ) -> Instance:
    return Instance(class_id, vis, np.zeros((H, W), bool) if occ is None else occ, score)


# --- COCO mask AP and VOC AP50, by hand ---------------------------------------------------------

#: Class 1's GT: rows 0-9 x cols 0-9 (100 px).
_G1 = _mask(slice(0, 10), slice(0, 10))
#: Class 2's GT: rows 12-15 x cols 0-4 (20 px).
_G2 = _mask(slice(12, 16), slice(0, 5))


def _three_class_image() -> tuple[list[Instance], list[Instance]]:
    """Class 1: a false positive (score 0.9) ranked above a detection of IoU 72 / 100 = 0.72
    (score 0.8). Class 2: an exact detection. Class 3: one false positive and no GT."""
    gt = [_inst(1, _G1), _inst(2, _G2)]
    pred = [_inst(1, _mask(slice(15, 20), slice(15, 20)), score=0.9),
            _inst(1, _mask(slice(0, 9), slice(0, 8)), score=0.8),  # 72 px inside the GT
            _inst(2, _G2, score=0.3),
            _inst(3, _mask(slice(18, 20), slice(0, 3)), score=0.95)]
    return gt, pred


def test_coco_mask_ap_by_hand_over_iou_thresholds_and_classes() -> None:
    """Class 1 at a threshold t <= 0.72 (0.50 ... 0.70: 5 of the 10): precision 1/2 at recall 1,
    so every one of the 101 recall points interpolates to 1/2: AP 0.5; above: no TP, AP 0. Over
    the 10 thresholds: 0.25; AP50 0.5. Class 2: AP 1 everywhere. Class 3 has no GT: no AP, out
    of the mean. mAP = (0.25 + 1) / 2, AP50 = (0.5 + 1) / 2."""
    gt, pred = _three_class_image()
    s = evaluate([(gt, pred)]).overall
    assert [c.class_id for c in s.classes] == [1, 2, 3]
    assert s.classes[0].ap == pytest.approx(0.25)
    assert s.classes[1].ap == pytest.approx(1.0)
    assert s.classes[2].ap is None
    assert s.map == pytest.approx(0.625)
    assert s.ap50 == pytest.approx(0.75)


def test_voc_amodal_ap50_by_hand_and_its_threshold() -> None:
    """Class 1: FP then TP (IoU 0.72): recall 0 -> 1 at precision 1/2: AP 0.5; class 2 AP 1;
    class 3 has no GT: not in the mean. At a matching threshold of 0.75 class 1's detection is
    an FP too (AP 0), while the COCO AP, which has its own thresholds, does not change."""
    gt, pred = _three_class_image()
    assert evaluate([(gt, pred)]).overall.voc_ap50_amodal == pytest.approx(0.75)
    strict = evaluate([(gt, pred)], iou_threshold=0.75).overall
    assert strict.voc_ap50_amodal == pytest.approx(0.5)
    assert strict.map == pytest.approx(0.625)
    assert (strict.classes[0].tp, strict.classes[0].fp, strict.classes[0].fn) == (0, 2, 1)


def test_both_aps_over_two_images_with_a_duplicate_detection() -> None:
    """Class 1, one GT per image (exact detections, so every IoU threshold agrees). Detections by
    score: 0.9 TP (image 1), 0.8 FP (image 2, on nothing), 0.7 TP (image 2), 0.6 a duplicate of
    image 1's GT (FP). Recall .5 .5 1 1, precision 1 1/2 2/3 1/2.
    VOC (all points): 0.5 * 1 + 0.5 * 2/3 = 5/6.
    COCO (101 points): recall thresholds 0 ... 0.50 (51) interpolate to 1, 0.51 ... 1 (50) to
    2/3: (51 + 50 * 2/3) / 101 = 253 / 303."""
    g_a = _mask(slice(0, 6), slice(0, 6))
    g_b = _mask(slice(10, 16), slice(10, 16))
    image1 = ([_inst(1, g_a)], [_inst(1, g_a, score=0.9), _inst(1, g_a, score=0.6)])
    image2 = ([_inst(1, g_b)], [_inst(1, _mask(slice(0, 3), slice(15, 20)), score=0.8),
                                _inst(1, g_b, score=0.7)])
    s = evaluate([image1, image2]).overall
    assert s.voc_ap50_amodal == pytest.approx(5 / 6)
    assert s.map == pytest.approx(253 / 303) and s.ap50 == pytest.approx(253 / 303)
    assert s.classes[0].ap == pytest.approx(253 / 303)
    assert s.num_images == 2


def test_aps_keep_images_apart_and_break_score_ties_by_input_order() -> None:
    """A detection in an image without GT is an FP even where another image has its GT. Image 1:
    GT A and an exact detection; image 2: no GT, a detection on A's pixels. Scores 0.6 / 0.9: FP
    first, precision 1/2 at recall 1: both APs 0.5. Equal scores: the earlier image's detection
    ranks first: TP then FP, AP 1; with the images in the other order, 0.5."""
    a = _mask(slice(2, 8), slice(2, 8))
    img_gt = lambda score: ([_inst(1, a)], [_inst(1, a, score=score)])  # noqa: E731
    img_fp = lambda score: ([], [_inst(1, a, score=score)])  # noqa: E731
    s = evaluate([img_gt(0.6), img_fp(0.9)]).overall
    assert s.voc_ap50_amodal == pytest.approx(0.5) and s.map == pytest.approx(0.5)
    assert (s.classes[0].tp, s.classes[0].fp) == (1, 1)
    tie = evaluate([img_gt(0.5), img_fp(0.5)]).overall
    assert tie.voc_ap50_amodal == pytest.approx(1.0) and tie.map == pytest.approx(1.0)
    reverse = evaluate([img_fp(0.5), img_gt(0.5)]).overall
    assert reverse.voc_ap50_amodal == pytest.approx(0.5) and reverse.map == pytest.approx(0.5)


def test_voc_ap_uses_the_amodal_masks_and_the_coco_ap_the_visible_ones() -> None:
    """GT: visible rows 0-4, occluded rows 5-9 (cols 0-9). A detection with the GT's visible mask
    and nothing occluded: visible IoU 1 (COCO AP 1), amodal IoU 50 / 100 = 0.5 (a VOC TP: AP 1).
    A detection of the whole amodal mask as visible: visible IoU 0.5 (COCO AP50 1, AP over the
    thresholds 1/10), amodal IoU 1 (VOC AP 1). One with the visible mask rows 0-3 x cols 0-8:
    visible IoU 36 / 50 = 0.72 (a TP at 0.50 ... 0.70: AP 5/10), amodal IoU 0.36: a VOC FP (AP 0)."""
    gt = [_inst(1, _mask(slice(0, 5), slice(0, 10)), _mask(slice(5, 10), slice(0, 10)))]
    visible_only = evaluate([(gt, [_inst(1, gt[0].visible, score=0.9)])]).overall
    assert visible_only.map == pytest.approx(1.0) and visible_only.voc_ap50_amodal == pytest.approx(1.0)
    as_visible = evaluate([(gt, [_inst(1, gt[0].amodal, score=0.9)])]).overall
    assert as_visible.ap50 == pytest.approx(1.0) and as_visible.map == pytest.approx(0.1)
    assert as_visible.voc_ap50_amodal == pytest.approx(1.0)
    short = evaluate([(gt, [_inst(1, _mask(slice(0, 4), slice(0, 9)), score=0.9)])]).overall
    assert short.voc_ap50_amodal == 0.0
    assert short.ap50 == pytest.approx(1.0) and short.map == pytest.approx(0.5)


def test_no_detections_give_every_class_with_gt_ap_zero() -> None:
    gt, _ = _three_class_image()
    s = evaluate([(gt, [])]).overall
    assert [c.ap for c in s.classes] == [0.0, 0.0]
    assert s.voc_ap50_amodal == 0.0
    # detections of one class only: the other class with GT has AP 0 in both means
    one = evaluate([(gt, [_inst(2, _G2, score=0.5)])]).overall
    assert [c.ap for c in one.classes] == [0.0, pytest.approx(1.0)]
    assert one.map == pytest.approx(0.5) and one.voc_ap50_amodal == pytest.approx(0.5)


# --- the evaluator's groups ----------------------------------------------------------------------


def _exact() -> tuple[list[Instance], list[Instance]]:
    """An exact TP of class 1 away from the corner: every IoU 1 (SQ 1)."""
    vis, occ = _mask(slice(2, 6), slice(2, 6)), _mask(slice(6, 8), slice(2, 6))
    return [_inst(1, vis, occ)], [_inst(1, vis, occ, score=0.9)]


def _half_occluded_tp_and_a_stray() -> tuple[list[Instance], list[Instance]]:
    """Class 1: visible exact, occluded IoU 50 / 100, background IoU 0 (union box rows 0-9 x
    cols 0-19: the GT has none, the prediction 50 px): SQ (0 + 1 + 0.5) / 3 = 0.5. Class 2: one FP."""
    gt = [_inst(1, _mask(slice(0, 10), slice(0, 10)), _mask(slice(0, 10), slice(10, 20)))]
    pred = [_inst(1, _mask(slice(0, 10), slice(0, 10)), _mask(slice(0, 10), slice(10, 15)), 0.9),
            _inst(2, _mask(slice(12, 14), slice(0, 2)), score=0.5)]
    return gt, pred


def test_groups_their_means_and_the_merged_overall_scores_by_hand() -> None:
    ev = OcclusionSegmentationEvaluator(compute_ap=False)
    ev.add(*_exact(), group="a")
    ev.add([], [], group="a")
    ev.add(*_half_occluded_tp_and_a_stray(), group="b")
    ev.add([], [], group="c")  # no class at all: left out of the group mean
    assert len(ev) == 4
    result = ev.compute()
    a, b, c = (result.groups[k] for k in ("a", "b", "c"))
    assert (a.num_images, b.num_images, c.num_images) == (2, 1, 1)
    assert (a.mpq, a.msq, a.mdq, a.msq_visible, a.msq_occluded) == (1.0,) * 5
    # b: class 1 PQ = SQ 0.5, DQ 1, SQ visible 1, occluded 0.5; class 2 (only an FP) all 0
    assert (b.mpq, b.msq, b.mdq, b.msq_visible, b.msq_occluded) == pytest.approx((0.25, 0.25, 0.5, 0.5, 0.25))
    assert c.num_classes == 0 and c.mpq == 0.0
    assert result.group_mean == pytest.approx(
        {"mpq": 0.625, "msq": 0.625, "mdq": 0.75, "msq_visible": 0.75, "msq_occluded": 0.625})
    # overall: class 1 sums both groups' TPs: SQ (1 + 0.5) / 2, visible 1, occluded 0.75, background 0.5
    o = result.overall
    assert o.num_images == 4
    one, two = o.classes
    assert (one.tp, one.fp, one.fn, two.tp, two.fp, two.fn) == (2, 0, 0, 0, 1, 0)
    assert (one.sq, one.sq_visible, one.sq_occluded, one.sq_background) == pytest.approx((0.75, 1.0, 0.75, 0.5))
    assert (o.mpq, o.mdq, o.msq_occluded) == pytest.approx((0.375, 0.5, 0.375))


def test_overall_merges_false_negatives_and_false_positives_of_every_group() -> None:
    gt, pred = _exact()
    result = evaluate([(gt, pred, 1), (gt, [], 2), ([], pred, 3), (gt, pred, 3)], compute_ap=False)
    c = result.overall.classes[0]
    assert (c.tp, c.fp, c.fn) == (2, 1, 1)
    assert c.dq == pytest.approx(2 / 3)  # 2 / (2 + 1/2 + 1/2)
    assert sorted(result.groups) == [1, 2, 3]
    assert result.groups[3].classes[0].dq == pytest.approx(1 / 1.5)


def test_group_mean_holds_the_ap_numbers_only_when_computed() -> None:
    gt, pred = _exact()
    with_ap = evaluate([(gt, pred, "x"), (gt, [], "y")]).group_mean
    assert with_ap is not None
    assert set(with_ap) == {"mpq", "msq", "mdq", "msq_visible", "msq_occluded", "map", "ap50", "voc_ap50_amodal"}
    assert with_ap["voc_ap50_amodal"] == pytest.approx(0.5) and with_ap["ap50"] == pytest.approx(0.5)
    empty = evaluate([([], [], "x")]).group_mean
    assert empty == {"mpq": 0.0, "msq": 0.0, "mdq": 0.0, "msq_visible": 0.0, "msq_occluded": 0.0,
                     "map": 0.0, "ap50": 0.0, "voc_ap50_amodal": 0.0}


def test_groups_are_all_or_nothing_and_the_message_says_which() -> None:
    ev = OcclusionSegmentationEvaluator()
    ev.add([], [])
    with pytest.raises(InvalidArgumentError, match=r"group is 'v1', but earlier images were added without a group"):
        ev.add([], [], group="v1")
    ev = OcclusionSegmentationEvaluator()
    ev.add([], [], group=0)  # 0 is a group (not None)
    with pytest.raises(InvalidArgumentError, match=r"group is None, but earlier images were added with a group"):
        ev.add([], [])
    assert len(ev) == 1 and list(ev.compute().groups) == [0]


def test_to_dict_carries_groups_and_their_mean() -> None:
    gt, pred = _exact()
    d = evaluate([(gt, pred, "x"), (gt, [], "y")], compute_ap=False).to_dict()
    assert set(d["groups"]) == {"x", "y"} and d["groups"]["y"]["classes"][0]["fn"] == 1
    assert d["group_mean"]["mpq"] == pytest.approx(0.5)
    assert (d["variant"], d["background"], d["num_images"], d["num_classes"]) == ("paper", "union_box", 2, 1)
    assert d["map"] is None and d["voc_ap50_amodal"] is None
    flat = evaluate([(gt, pred)], compute_ap=False).to_dict()
    assert flat["groups"] == {} and flat["group_mean"] is None


# --- evaluate_annotations ------------------------------------------------------------------------


def _record(mask: np.ndarray, score: float | None = None) -> InstanceRecord:
    return InstanceRecord.from_amodal(1, mask, mask, score=score)


_CATS = [Category(1, "box")]


def test_annotation_sets_with_a_repeated_file_name_are_refused() -> None:
    image = ImageRecord("a.png", W, H, [_record(_G1)])
    ok = AnnotationSet([image], _CATS)
    twice = AnnotationSet([image, ImageRecord("a.png", W, H)], _CATS)
    with pytest.raises(InvalidArgumentError, match=r"^pred set repeats image file 'a.png'$"):
        evaluate_annotations(ok, twice)
    with pytest.raises(InvalidArgumentError, match=r"^gt set repeats image file 'a.png'$"):
        evaluate_annotations(twice, ok)


def test_unknown_prediction_images_are_named_five_at_most() -> None:
    gt = AnnotationSet([ImageRecord("a.png", W, H, [_record(_G1)])], _CATS)
    pred = AnnotationSet([ImageRecord(f"c{k}.png", W, H) for k in (5, 3, 1, 0, 4, 2)], _CATS)
    with pytest.raises(InvalidArgumentError) as info:
        evaluate_annotations(gt, pred)
    assert str(info.value) == ("prediction images ['c0.png', 'c1.png', 'c2.png', 'c3.png', 'c4.png'] "
                               "are not in the GT set")


def test_annotation_groups_unhashable_values_by_their_text() -> None:
    gt = AnnotationSet([ImageRecord("a.png", W, H, [_record(_G1)], extra={"video": ["v", 1]}),
                        ImageRecord("b.png", W, H, [_record(_G2)], extra={"video": 7})], _CATS)
    pred = AnnotationSet([ImageRecord("a.png", W, H, [_record(_G1, 0.9)])], _CATS)
    result = evaluate_annotations(gt, pred, group_by="video", compute_ap=False)
    assert set(result.groups) == {"['v', 1]", 7}
    assert result.groups["['v', 1]"].mpq == 1.0 and result.groups[7].mpq == 0.0
    with pytest.raises(InvalidArgumentError, match=r"GT image 'a.png' has no extra key 'scene' to group by"):
        evaluate_annotations(gt, pred, group_by="scene")


def test_annotation_evaluation_passes_its_options_on() -> None:
    """GT: class 1 visible rows 0-4, occluded rows 5-9 (cols 0-9); the prediction sees the same
    visible mask and nothing occluded: visible IoU 1, amodal 0.5."""
    gt_inst = _inst(1, _mask(slice(0, 5), slice(0, 10)), _mask(slice(5, 10), slice(0, 10)))
    gt = AnnotationSet([ImageRecord("a.png", W, H, [InstanceRecord.from_amodal(1, gt_inst.amodal, gt_inst.visible)])],
                       _CATS)
    pred = AnnotationSet([ImageRecord("a.png", W, H, [_record(gt_inst.visible, 0.9)])], _CATS)
    paper = evaluate_annotations(gt, pred).overall
    # paper: matched on visible (IoU 1); union box rows 0-9: GT background none, predicted 50 px
    # -> 0; visible 1; occluded: GT 50 px, prediction none -> 0: SQ 1/3
    assert paper.mpq == pytest.approx(1 / 3) and paper.map == pytest.approx(1.0)
    # authors: amodal IoU 0.5 matches; SQ (1 + 0) / 2
    authors = evaluate_annotations(gt, pred, variant="authors").overall
    assert authors.variant == "authors" and authors.mpq == pytest.approx(0.5)
    # a stricter threshold: the authors' amodal IoU 0.5 no longer matches
    strict = evaluate_annotations(gt, pred, variant="authors", iou_threshold=0.6).overall
    assert strict.mpq == 0.0 and strict.voc_ap50_amodal == 0.0
    assert evaluate_annotations(gt, pred, compute_ap=False).overall.map is None
    own = evaluate_annotations(gt, pred, background="own_boxes").overall
    # own boxes: the GT's amodal box has no background, the prediction's neither: IoU 1
    assert own.background == "own_boxes" and own.mpq == pytest.approx(2 / 3)


def test_evaluate_needs_pairs_or_triples() -> None:
    gt, pred = _exact()
    with pytest.raises(InvalidArgumentError, match=r"^image 1 is a tuple of 4; expected \(gt, pred\) or \(gt, pred, group\)$"):
        evaluate([(gt, pred), (gt, pred, "g", "extra")])
    with pytest.raises(InvalidArgumentError, match="image 0 is a tuple of 1"):
        evaluate([(gt,)])


# --- matching details and argument checks --------------------------------------------------------


def test_a_wholly_hidden_gt_is_ignored_and_so_is_a_prediction_on_it() -> None:
    """A fully occluded object: the paper's visible masks never match it (IoU 0 when both are
    empty), the authors' amodal ones do (IoU 1); either way it is neither a TP nor an FN, and the
    prediction on it is no FP."""
    occ = _mask(slice(0, 4), slice(0, 4))
    gt = [_inst(1, np.zeros((H, W), bool), occ)]
    pred = [_inst(1, np.zeros((H, W), bool), occ, score=0.9)]
    for variant in ("paper", "authors"):
        matching = match_instances(gt, pred, variant=variant)
        assert matching.matches == () and matching.false_positives == () and matching.false_negatives == ()
        assert matching.ignored_predictions == (0,) and matching.hidden_gt == (0,)
        (m,) = matching.hidden_matches
        assert m.match_iou == 1.0 and m.iou_occluded == 1.0
        result = evaluate([(gt, pred)], variant=variant).overall
        assert result.num_classes == 0 and result.map == 0.0 and result.voc_ap50_amodal == 0.0
    assert match_instances(gt, pred, variant="authors").hidden_matches[0].sq == pytest.approx(0.75)  # empty IoU 0.5
    elsewhere = [_inst(1, np.zeros((H, W), bool), _mask(slice(10, 14), slice(10, 14)), score=0.9)]
    assert match_instances(gt, elsewhere).false_positives == (0,)  # not on it: a false positive


def test_a_prediction_on_a_wholly_hidden_gt_costs_no_ap() -> None:
    """Beside a visible object found exactly, a second detection on the hidden one leaves both
    APs at 1 (it would be a false positive above the true one's score otherwise)."""
    seen, occ = _mask(slice(10, 14), slice(10, 14)), _mask(slice(0, 4), slice(0, 4))
    none = np.zeros((H, W), bool)
    gt = [_inst(1, seen, none), _inst(1, none, occ)]
    pred = [_inst(1, seen, none, score=0.5), _inst(1, occ, none, score=0.9)]  # the hidden one, called visible
    for variant, mpq in (("paper", 1.0), ("authors", 0.75)):  # the authors' empty occluded IoU is 0.5
        result = evaluate([(gt, pred)], variant=variant).overall
        assert (result.mpq, result.map, result.voc_ap50_amodal) == pytest.approx((mpq, 1.0, 1.0))
        assert result.classes[0].tp == 1 and result.classes[0].fp == 0 and result.classes[0].fn == 0


def test_mask_class_iou_by_hand() -> None:
    a = _mask(slice(0, 2), slice(0, 3))  # 6 px
    b = _mask(slice(1, 3), slice(0, 3))  # 6 px, 3 shared
    assert mask_class_iou(a, b) == pytest.approx(3 / 9)
    assert mask_class_iou(a, b, empty=0.5) == pytest.approx(3 / 9)  # ``empty`` only for two empty masks
    assert mask_class_iou(a, a, empty=0.0) == 1.0
    none = np.zeros((H, W), bool)
    assert mask_class_iou(none, none, empty=0.25) == 0.25


def test_iou_threshold_checks() -> None:
    for bad in (True, "0.5", None):
        with pytest.raises(InvalidArgumentError, match=r"iou_threshold must be a number in \(0, 1\], got "):
            OcclusionSegmentationEvaluator(iou_threshold=bad)  # type: ignore[arg-type]
    for bad in (0.0, -0.1, 1.01):
        with pytest.raises(InvalidArgumentError, match=rf"^iou_threshold must be in \(0, 1\], got {bad}$"):
            OcclusionSegmentationEvaluator(iou_threshold=bad)
    for good in (1, 1.0, np.float32(0.25)):
        assert OcclusionSegmentationEvaluator(iou_threshold=good).iou_threshold == float(good)
    gt, pred = _exact()
    assert len(match_instances(gt, pred, iou_threshold=1).matches) == 1


def test_variant_background_and_instance_checks_name_the_bad_value() -> None:
    with pytest.raises(InvalidArgumentError, match=r"^variant must be one of \('paper', 'authors'\), got 'coco'$"):
        match_instances([], [], variant="coco")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError,
                       match=r"^background must be one of \('union_box', 'own_boxes'\), got 'box'$"):
        OcclusionSegmentationEvaluator(background="box")  # type: ignore[arg-type]
    vis = _mask(slice(0, 2), slice(0, 2))
    with pytest.raises(InvalidArgumentError, match=r"^pred instance 1 has no score; expected a finite number$"):
        match_instances([], [_inst(1, vis, score=0.5), _inst(1, vis, score=None)])
    assert len(match_instances([_inst(1, vis, score=None)], [_inst(1, vis)]).matches) == 1  # GT needs none
    with pytest.raises(InvalidArgumentError, match=r"^pred instance 0 is a dict; expected an Instance"):
        match_instances([], [{}])  # type: ignore[list-item]
    with pytest.raises(InvalidArgumentError, match=r"one shape, got \[\(3, 3\), \(20, 20\)\]"):
        match_instances([_inst(1, vis)], [Instance(1, np.ones((3, 3), bool), np.zeros((3, 3), bool), 0.5)])


def test_table_truncates_names_and_prints_ap_in_percent() -> None:
    gt, pred = _three_class_image()
    lines = evaluate([(gt, pred)]).overall.table({1: "a class name longer than twenty"}).splitlines()
    assert lines[2].startswith("a class name longer ") and "twenty" not in lines[2]
    ap_column = lines[0].split().index("AP")
    assert lines[2][:20].strip() == "a class name longer"
    row1 = lines[2][20:].split()
    assert row1[ap_column - 1] == "25.0"  # class 1's AP 0.25
    assert lines[4].split()[0] == "3" and lines[4].split()[ap_column] == "-"  # class 3: no GT, no AP
    assert lines[-1].split()[-1] == "62.5"  # the mean row ends with the mAP


# --- more hand cases: detection ranks, duplicates, images without detections ---------------------


def test_a_false_positive_ranked_first_does_not_stop_the_matching() -> None:
    gt, pred = _three_class_image()
    one = evaluate([(gt, pred)], compute_ap=False).overall.classes[0]
    assert (one.tp, one.fp, one.fn) == (1, 1, 0) and one.sq_visible == pytest.approx(0.72)


def test_voc_ap_counts_gt_of_images_without_detections_and_every_duplicate() -> None:
    """Image 1: GT A, no detection; image 2: GT B detected exactly: recall 1/2 at precision 1:
    VOC AP 0.5; COCO's 101 recall points interpolate to 1 at recall 0 ... 0.50 (51 of them), to
    0 above: 51 / 101. Three exact detections of one GT: TP, then two FPs (the GT stays taken):
    AP 1. Two GT in one image, one detected: VOC AP 0.5."""
    a, b = _mask(slice(0, 6), slice(0, 6)), _mask(slice(10, 16), slice(10, 16))
    s = evaluate([([_inst(1, a)], []), ([_inst(1, b)], [_inst(1, b, score=0.9)])]).overall
    assert s.voc_ap50_amodal == pytest.approx(0.5) and s.map == pytest.approx(51 / 101)
    triple = evaluate([([_inst(1, a)], [_inst(1, a, score=x) for x in (0.9, 0.8, 0.7)])]).overall
    assert triple.voc_ap50_amodal == pytest.approx(1.0) and triple.map == pytest.approx(1.0)
    assert (triple.classes[0].tp, triple.classes[0].fp) == (1, 2)
    pair = evaluate([([_inst(1, a), _inst(1, b)], [_inst(1, b, score=0.9)])]).overall
    assert pair.voc_ap50_amodal == pytest.approx(0.5) and pair.classes[0].fn == 1


def test_coco_ap_keeps_a_hundred_detections_per_image() -> None:
    """Ten one-pixel false positives ranked above the one exact detection: precision 1/11 at
    recall 1 (both APs), which a limit of ten detections would cut to 0."""
    gt = [_inst(1, _G1)]
    pred = [_inst(1, _mask(slice(19, 20), slice(c, c + 1)), score=0.9 - 0.01 * c) for c in range(10)]
    s = evaluate([(gt, [*pred, _inst(1, _G1, score=0.1)])]).overall
    assert s.map == pytest.approx(1 / 11) and s.ap50 == pytest.approx(1 / 11)
    assert s.classes[0].ap == pytest.approx(1 / 11) and s.voc_ap50_amodal == pytest.approx(1 / 11)


def test_per_class_ap_counts_large_objects() -> None:
    """A 36 x 36 object (1296 px, 'large' in COCO's area ranges) detected exactly: AP 1 for its
    class as for the mean (all areas count)."""
    vis = np.zeros((40, 40), bool)
    vis[2:38, 2:38] = True
    gt = [Instance(1, vis, np.zeros_like(vis), 1.0)]
    s = evaluate([(gt, [Instance(1, vis, np.zeros_like(vis), 0.9)])]).overall
    assert s.map == pytest.approx(1.0) and s.classes[0].ap == pytest.approx(1.0)


def test_every_missed_instance_counts() -> None:
    s = evaluate([([_inst(1, _G1), _inst(1, _G2)], [_inst(1, _G1, score=0.5)])], compute_ap=False).overall
    assert (s.classes[0].tp, s.classes[0].fn) == (1, 1)
    s = evaluate([([_inst(1, _G1), _inst(1, _G2)], [])], compute_ap=False).overall
    assert s.classes[0].fn == 2


def test_annotation_images_without_groups_are_all_evaluated() -> None:
    gt = AnnotationSet([ImageRecord("a.png", W, H, [_record(_G1)]), ImageRecord("b.png", W, H, [_record(_G2)])],
                       _CATS)
    pred = AnnotationSet([ImageRecord("a.png", W, H, [_record(_G1, 0.9)])], _CATS)
    s = evaluate_annotations(gt, pred, compute_ap=False).overall
    assert s.num_images == 2 and (s.classes[0].tp, s.classes[0].fn) == (1, 1) and s.mpq == pytest.approx(2 / 3)


def test_the_evaluator_names_a_bad_gt_or_prediction() -> None:
    ev = OcclusionSegmentationEvaluator()
    expected = "{} instance 0 is a object; expected an Instance (pilepick.core.instance.Instance)"
    with pytest.raises(InvalidArgumentError) as info:
        ev.add([object()], [])
    assert str(info.value) == expected.format("gt")
    with pytest.raises(InvalidArgumentError) as info:
        ev.add([], [object()])
    assert str(info.value) == expected.format("pred")
    with pytest.raises(InvalidArgumentError) as info:
        match_instances([object()], [])
    assert str(info.value) == expected.format("gt")


def test_table_mean_row_and_its_rule() -> None:
    """The three-class image (paper): SQ visible 0.72, 1, 0 -> mean 57.3 %; occluded (both empty:
    1) 1, 1, 0 -> 66.7 %; mAP 62.5 %."""
    gt, pred = _three_class_image()
    lines = evaluate([(gt, pred)]).overall.table().splitlines()
    assert set(lines[-2]) == {"-"} and len(lines[-2]) == len(lines[0])
    assert lines[-1].split()[4:] == ["57.3", "66.7", "62.5"]
