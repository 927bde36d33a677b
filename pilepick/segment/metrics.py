"""Panoptic Quality for instance occlusion segmentation, and mask AP: the evaluator.

This module accumulates images and computes the scores; the matching of one image is
:mod:`pilepick.segment.matching`, the result types :mod:`pilepick.segment.scores`, the AP
numbers :mod:`pilepick.segment.mask_ap`.

The paper ("A METRIC FOR INSTANCE OCCLUSION SEGMENTATION") scores each instance by three
mask classes, background / visible / occluded:

* **Matching.** Per image and per class, predictions are taken by score, highest first
  (ties keep input order), and each is matched to the still unmatched ground-truth (GT)
  instance of the same class with the highest IoU, if that IoU is >= ``iou_threshold``
  (0.5). Unmatched predictions are false positives (FP), unmatched GT false negatives (FN).
  The ``"paper"`` variant matches on the **visible** masks (the paper's text); the
  ``"authors"`` variant on the **amodal** masks, visible | occluded (the authors' code).
  The matching IoU is the plain ``|p & g| / |p | g|``, and 0 when both masks are empty, so
  an instance with an empty matching mask is never matched. ``"paper"`` falls back to the
  best GT still free; ``"authors"`` matches VOC-style as the authors' code: a prediction
  whose best GT (over all GT of its class) is already taken is a false positive.
* **Wholly hidden GT are ignored.** A GT instance with no visible pixel (its whole silhouette
  lies under others) is neither a TP nor an FN, and a prediction matched to it is no FP, in
  both variants and in every AP below: the authors' code drops such instances, and no
  annotator could draw one. (The paper's visible matching can never match one, so counting it
  would cap every score below 1.) :mod:`pilepick.segment.breakdown` still counts them, apart.
* **SQ per true positive (TP).** ``"paper"``: the mean of IoU_background, IoU_visible and
  IoU_occluded (``SQ_multi``). ``"authors"``: the mean of IoU_visible and IoU_occluded.
* **Mask-class IoU.** Two empty masks of a class (e.g. neither GT nor prediction has an
  occluded part) agree perfectly: IoU 1 (``"paper"``); the authors' code returns 0.5 there
  (its overlap function's empty-union value), so with ``"authors"`` a perfect prediction
  of an unoccluded object scores SQ 0.75. One empty and one not: IoU 0.
* **Background region** (``"paper"`` only; the paper leaves it open). Over a whole image
  background IoU would be ~1 for every pair, so it is taken inside a box.
  ``background="union_box"`` (default): one region ``R`` for the pair, the smallest
  axis-aligned box holding both the GT and the predicted amodal masks; background of an
  instance is ``R & ~amodal``. This is symmetric in GT and prediction and sees every pixel
  that either calls "object". ``background="own_boxes"``: each instance's background is
  taken inside its own amodal box, ``box(amodal) & ~amodal`` (as the authors' per-instance
  labels are cropped to the instance's box). Visible and occluded IoUs are the same either way.
* **Per class** (classes with neither GT nor predictions are skipped):
  ``DQ = TP / (TP + FP/2 + FN/2)``, ``SQ = sum(SQ per TP) / TP``, ``PQ = SQ * DQ``, and the
  SQs of the visible and the occluded IoUs alone. With no TP, SQ (and its parts) is 0.
  Counts and IoU sums are accumulated over the whole dataset first, then divided: this is
  not a mean of per-image PQs.
* **Means** (mPQ, mSQ, mDQ, mSQ_visible, mSQ_occluded) are over the evaluated classes
  (``"paper"``: every class with GT or predictions; a class with only false positives counts
  as PQ 0). ``"authors"``: only classes with GT enter the means (the authors' PQ is NaN for
  the others and their class mean skips NaN); such a class is still listed, with
  ``in_mean`` False. An empty evaluation has no class: every mean is then 0.0, and
  ``num_classes`` says 0.
* **Groups.** The authors evaluate each test video separately and average. Give each image
  a ``group`` key to get one result per group and the mean of each summary number over
  the groups that evaluated at least one class.
* **Mask AP** of the visible masks (:mod:`pilepick.segment.mask_ap`): pycocotools ``COCOeval`` (``iouType="segm"``) on RLE
  visible masks, AP@[.5:.95] and AP50 (at most 100 detections per image). A category
  contributes only if it has GT; with no GT at all, AP is 0.0.
* **VOC AP50 of the amodal masks** (``voc_ap50_amodal``): the authors' ``map``, the number
  that compares with the paper's mAP column. Per class with GT, detections by score matched
  VOC-style at amodal IoU >= 0.5 (a detection whose best GT is taken is a false positive),
  AP = area under the precision envelope (all points, VOC 2010+); mean over classes with GT.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pilepick.core.errors import InvalidArgumentError
from pilepick.core.instance import Instance
from pilepick.data.records import AnnotationSet, InstanceRecord
from pilepick.segment.mask_ap import ImageForAP, visible_mask_ap, voc_amodal_ap50
from pilepick.segment.matching import (Background, ImageMatching, Variant, check_background, check_iou_threshold,
                                       check_variant, checked_instances, match_instances)
from pilepick.segment.scores import SUMMARY_KEYS, ClassScores, EvaluationResult, SummaryScores

__all__ = [
    "OcclusionSegmentationEvaluator",
    "evaluate",
    "evaluate_annotations",
    "instances_from_records",
]


def instances_from_records(
    records: Iterable[InstanceRecord], *, default_score: float = 1.0
) -> list[Instance]:
    """Convert :class:`pilepick.data.coco.InstanceRecord` s (amodal + visible masks).

    ``occluded = amodal & ~visible``; ``score`` is the record's, or ``default_score`` when
    it has none (ground truth).
    """
    return [
        Instance(
            class_id=r.category_id,
            visible=r.visible,
            occluded=r.occluded,
            score=default_score if r.score is None else r.score,
        )
        for r in records
    ]


# --- accumulation ----------------------------------------------------------------------------


@dataclass
class _Tally:
    tp: int = 0
    fp: int = 0
    fn: int = 0
    sq: float = 0.0
    visible: float = 0.0
    occluded: float = 0.0
    background: float = 0.0


class OcclusionSegmentationEvaluator:
    """Accumulates matches over many images, then computes PQ (and mask AP).

    Usage::

        ev = OcclusionSegmentationEvaluator()
        for gt, pred, video in data:
            ev.add(gt, pred, group=video)
        result = ev.compute()
    """

    def __init__(
        self, *, variant: Variant = "paper", iou_threshold: float = 0.5, compute_ap: bool = True,
        background: Background = "union_box",
    ) -> None:
        self.variant: str = check_variant(variant)
        self.iou_threshold = check_iou_threshold(iou_threshold)
        self.background: str = check_background(background)
        self.compute_ap = bool(compute_ap)
        self._tallies: dict[Hashable, dict[int, _Tally]] = {}  # group -> class -> tally
        self._images: list[tuple[Hashable, ImageForAP | None]] = []
        self._grouped: bool | None = None

    def __len__(self) -> int:
        return len(self._images)

    def add(self, gt: Sequence[Any], pred: Sequence[Any], *, group: Hashable = None) -> ImageMatching:
        """Match one image's predictions to its GT and accumulate the counts.

        Args:
            gt, pred: the image's instances (see :func:`match_instances`).
            group: the image's group key (e.g. video name); either every image has one or
                none does.

        Returns:
            The image's matching.
        """
        grouped = group is not None
        if self._grouped is not None and grouped != self._grouped:
            raise InvalidArgumentError(
                f"group is {group!r}, but earlier images were added "
                f"{'with' if self._grouped else 'without'} a group; give every image a group or none"
            )
        self._grouped = grouped
        gt_i, pred_i = checked_instances(gt, "gt"), checked_instances(pred, "pred")
        matching = match_instances(gt_i, pred_i, variant=self.variant,  # type: ignore[arg-type]
                                   iou_threshold=self.iou_threshold,
                                   background=self.background)  # type: ignore[arg-type]
        tallies = self._tallies.setdefault(group, {})
        for m in matching.matches:
            t = tallies.setdefault(gt_i[m.gt_index].class_id, _Tally())
            t.tp += 1
            t.sq += m.sq
            t.visible += m.iou_visible
            t.occluded += m.iou_occluded
            t.background += m.iou_background
        for k in matching.false_positives:
            tallies.setdefault(pred_i[k].class_id, _Tally()).fp += 1
        for k in matching.false_negatives:
            tallies.setdefault(gt_i[k].class_id, _Tally()).fn += 1
        for_ap = ImageForAP.of(gt_i, pred_i, matching.ignored_predictions) if self.compute_ap else None
        self._images.append((group, for_ap))
        return matching

    def compute(self) -> EvaluationResult:
        """Scores of everything added so far (see the module doc for the definitions)."""
        all_groups = list(self._tallies)
        overall = self._summary(all_groups)
        if not self._grouped:
            return EvaluationResult(overall=overall)
        groups = {g: self._summary([g]) for g in all_groups}
        scored = [s for s in groups.values() if s.num_classes]
        mean = {
            key: (float(np.mean([getattr(s, key) for s in scored])) if scored else 0.0)
            for key in SUMMARY_KEYS
            if getattr(overall, key) is not None
        }
        return EvaluationResult(overall=overall, groups=groups, group_mean=mean)

    def _summary(self, groups: list[Hashable]) -> SummaryScores:
        merged: dict[int, _Tally] = {}
        for g in groups:
            for class_id, t in self._tallies[g].items():
                m = merged.setdefault(class_id, _Tally())
                for name in ("tp", "fp", "fn", "sq", "visible", "occluded", "background"):
                    setattr(m, name, getattr(m, name) + getattr(t, name))
        wanted = set(groups)
        images = [im for g, im in self._images if g in wanted]
        per_class_ap: dict[int, float] = {}
        map_, ap50, voc = None, None, None
        if self.compute_ap:
            map_, ap50, per_class_ap = visible_mask_ap(images)  # type: ignore[arg-type]
            voc = voc_amodal_ap50(images, self.iou_threshold)  # type: ignore[arg-type]
        authors = self.variant == "authors"
        classes = tuple(
            _class_scores(c, merged[c], per_class_ap.get(c),
                          in_mean=not authors or merged[c].tp + merged[c].fn > 0)
            for c in sorted(merged)
        )
        counted = [c for c in classes if c.in_mean]
        return SummaryScores(
            variant=self.variant,
            num_images=len(images),
            classes=classes,
            mpq=_mean(c.pq for c in counted),
            msq=_mean(c.sq for c in counted),
            mdq=_mean(c.dq for c in counted),
            msq_visible=_mean(c.sq_visible for c in counted),
            msq_occluded=_mean(c.sq_occluded for c in counted),
            map=map_,
            ap50=ap50,
            voc_ap50_amodal=voc,
            background=self.background,
        )


def _class_scores(class_id: int, t: _Tally, ap: float | None, *, in_mean: bool = True) -> ClassScores:
    denominator = t.tp + 0.5 * t.fp + 0.5 * t.fn
    dq = t.tp / denominator if denominator else 0.0
    sq = t.sq / t.tp if t.tp else 0.0
    return ClassScores(
        class_id=class_id,
        tp=t.tp,
        fp=t.fp,
        fn=t.fn,
        pq=sq * dq,
        sq=sq,
        dq=dq,
        sq_visible=t.visible / t.tp if t.tp else 0.0,
        sq_occluded=t.occluded / t.tp if t.tp else 0.0,
        sq_background=t.background / t.tp if t.tp else 0.0,
        ap=ap,
        in_mean=in_mean,
    )


def _mean(values: Iterable[float]) -> float:
    vals = list(values)
    return float(np.mean(vals)) if vals else 0.0


def evaluate(
    images: Iterable[tuple[Sequence[Any], Sequence[Any]] | tuple[Sequence[Any], Sequence[Any], Hashable]],
    *,
    variant: Variant = "paper",
    iou_threshold: float = 0.5,
    compute_ap: bool = True,
    background: Background = "union_box",
) -> EvaluationResult:
    """Evaluate ``(gt, pred)`` or ``(gt, pred, group)`` tuples, one per image."""
    ev = OcclusionSegmentationEvaluator(variant=variant, iou_threshold=iou_threshold,
                                        compute_ap=compute_ap, background=background)
    for k, item in enumerate(images):
        if len(item) not in (2, 3):
            raise InvalidArgumentError(
                f"image {k} is a tuple of {len(item)}; expected (gt, pred) or (gt, pred, group)"
            )
        ev.add(item[0], item[1], group=item[2] if len(item) == 3 else None)
    return ev.compute()


def evaluate_annotations(
    gt: AnnotationSet,
    pred: AnnotationSet,
    *,
    group_by: str | None = None,
    variant: Variant = "paper",
    iou_threshold: float = 0.5,
    compute_ap: bool = True,
    background: Background = "union_box",
) -> EvaluationResult:
    """Evaluate a prediction :class:`~pilepick.data.coco.AnnotationSet` against its GT set.

    Images are paired by ``file_name``; a GT image without a prediction image counts as
    predicted empty. ``group_by`` names a GT image ``extra`` key (e.g. ``"video"``) whose
    value groups the images.

    Raises:
        InvalidArgumentError: a prediction image that is not in the GT set, repeated file
            names, or an image lacking the ``group_by`` key.
    """
    by_name = _images_by_name("pred", pred)
    _images_by_name("gt", gt)
    unknown = sorted(set(by_name) - {im.file_name for im in gt.images})
    if unknown:
        raise InvalidArgumentError(f"prediction images {unknown[:5]} are not in the GT set")
    items: list[tuple[Any, ...]] = []
    for image in gt.images:
        predicted = by_name[image.file_name].instances if image.file_name in by_name else []
        if group_by is None:
            items.append((image.instances, predicted))
            continue
        if group_by not in image.extra:
            raise InvalidArgumentError(
                f"GT image {image.file_name!r} has no extra key {group_by!r} to group by"
            )
        group = image.extra[group_by]
        items.append((image.instances, predicted, group if isinstance(group, Hashable) else str(group)))
    return evaluate(items, variant=variant, iou_threshold=iou_threshold,  # type: ignore[arg-type]
                    compute_ap=compute_ap, background=background)


def _images_by_name(which: str, annotations: AnnotationSet) -> dict[str, Any]:
    by_name: dict[str, Any] = {}
    for image in annotations.images:
        if image.file_name in by_name:
            raise InvalidArgumentError(f"{which} set repeats image file {image.file_name!r}")
        by_name[image.file_name] = image
    return by_name
