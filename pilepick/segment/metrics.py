"""Panoptic Quality for instance occlusion segmentation, and mask AP of the visible masks.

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
* **Mask AP** of the visible masks: pycocotools ``COCOeval`` (``iouType="segm"``) on RLE
  visible masks, AP@[.5:.95] and AP50 (at most 100 detections per image). A category
  contributes only if it has GT; with no GT at all, AP is 0.0.
* **VOC AP50 of the amodal masks** (``voc_ap50_amodal``): the authors' ``map``, the number
  that compares with the paper's mAP column. Per class with GT, detections by score matched
  VOC-style at amodal IoU >= 0.5 (a detection whose best GT is taken is a false positive),
  AP = area under the precision envelope (all points, VOC 2010+); mean over classes with GT.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Hashable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np
from pycocotools import mask as mask_utils
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

from pilepick.core.instance import Instance
from pilepick.data.coco import AnnotationSet, InstanceRecord
from pilepick.core.errors import InvalidArgumentError

__all__ = [
    "AUTHORS_EMPTY_IOU",
    "Background",
    "ClassScores",
    "EvaluationResult",
    "ImageMatching",
    "Match",
    "OcclusionInstance",
    "OcclusionSegmentationEvaluator",
    "SummaryScores",
    "Variant",
    "evaluate",
    "evaluate_annotations",
    "instances_from_records",
    "mask_class_iou",
    "match_instances",
]

Variant = Literal["paper", "authors"]
_VARIANTS = ("paper", "authors")
Background = Literal["union_box", "own_boxes"]
_BACKGROUNDS = ("union_box", "own_boxes")
#: The authors' mask IoU when both masks are empty (their overlap function's empty-union value).
AUTHORS_EMPTY_IOU = 0.5
_SUMMARY_KEYS = ("mpq", "msq", "mdq", "msq_visible", "msq_occluded", "map", "ap50", "voc_ap50_amodal")


# --- instances -------------------------------------------------------------------------------


#: The metric's instance type is the project's one validated instance type.
OcclusionInstance = Instance


def instances_from_records(
    records: Iterable[InstanceRecord], *, default_score: float = 1.0
) -> list[OcclusionInstance]:
    """Convert :class:`pilepick.data.coco.InstanceRecord` s (amodal + visible masks).

    ``occluded = amodal & ~visible``; ``score`` is the record's, or ``default_score`` when
    it has none (ground truth).
    """
    return [
        OcclusionInstance(
            class_id=r.category_id,
            visible=r.visible,
            occluded=r.occluded,
            score=default_score if r.score is None else r.score,
        )
        for r in records
    ]


def _checked_instances(items: Iterable[Any], role: str) -> list[OcclusionInstance]:
    """``items`` as a list, each an :class:`OcclusionInstance` (the project's one instance type,
    which ``InstanceRecord``, ``PerceivedInstance`` and the ground truth's ``InstanceTruth`` are);
    ``role`` "gt" or "pred". A prediction must have a score."""
    out = list(items)
    for k, item in enumerate(out):
        if not isinstance(item, Instance):
            raise InvalidArgumentError(
                f"{role} instance {k} is a {type(item).__name__}; expected an OcclusionInstance "
                "(pilepick.core.instance.Instance)"
            )
        if role == "pred" and item.score is None:
            raise InvalidArgumentError(f"pred instance {k} has no score; expected a finite number")
    return out


# --- matching one image ----------------------------------------------------------------------


def mask_class_iou(a: np.ndarray, b: np.ndarray, *, empty: float = 1.0) -> float:
    """IoU of two bool masks of one mask class; ``empty`` (1.0, the authors' code: 0.5) when
    both are empty."""
    union = int(np.count_nonzero(a | b))
    if union == 0:
        return float(empty)
    return int(np.count_nonzero(a & b)) / union


@dataclass(frozen=True)
class Match:
    """A true positive: prediction ``pred_index`` matched to GT ``gt_index``.

    IoUs are fractions in [0, 1]; ``sq`` is this pair's SQ term for the variant used.
    """

    pred_index: int
    gt_index: int
    match_iou: float
    iou_background: float
    iou_visible: float
    iou_occluded: float
    sq: float


@dataclass(frozen=True)
class ImageMatching:
    """The matching of one image: TPs, and the indices of FP predictions and FN GTs."""

    matches: tuple[Match, ...]
    false_positives: tuple[int, ...]
    false_negatives: tuple[int, ...]


def match_instances(
    gt: Sequence[Any],
    pred: Sequence[Any],
    *,
    variant: Variant = "paper",
    iou_threshold: float = 0.5,
    background: Background = "union_box",
) -> ImageMatching:
    """Greedy per-class matching of one image's predictions to its GT (see module doc).

    Args:
        gt, pred: instances of one image (:class:`OcclusionInstance` s; predictions with a score),
            all with masks of one shape ``(H, W)``.
        variant: ``"paper"`` (match on visible with fallback to the best free GT, SQ over
            bg/visible/occluded, empty-vs-empty IoU 1) or ``"authors"`` (the authors' code:
            match on amodal VOC-style, SQ over visible/occluded, empty-vs-empty IoU 0.5).
        iou_threshold: minimum matching IoU, in (0, 1].
        background: the background term's region, ``"union_box"`` or ``"own_boxes"``
            (``"paper"`` only).
    """
    variant = _check_variant(variant)
    iou_threshold = _check_iou_threshold(iou_threshold)
    background = _check_background(background)
    gt_i, pred_i = _checked_instances(gt, "gt"), _checked_instances(pred, "pred")
    _check_shapes(gt_i, pred_i)
    matches: list[Match] = []
    matched_gt: set[int] = set()
    matched_pred: set[int] = set()
    for class_id in sorted({g.class_id for g in gt_i} | {p.class_id for p in pred_i}):
        g_idx = [k for k, g in enumerate(gt_i) if g.class_id == class_id]
        p_idx = [k for k, p in enumerate(pred_i) if p.class_id == class_id]
        p_idx.sort(key=lambda k: -pred_i[k].score)  # stable: ties keep input order
        if not g_idx or not p_idx:
            continue
        ious = _iou_matrix(
            [_matching_mask(pred_i[k], variant) for k in p_idx],
            [_matching_mask(gt_i[k], variant) for k in g_idx],
        )
        free = np.ones(len(g_idx), dtype=bool)
        for row, pk in enumerate(p_idx):
            # paper: best free GT; authors (VOC): best GT, a false positive if already taken
            candidates = np.where(free, ious[row], -1.0) if variant == "paper" else ious[row]
            col = int(np.argmax(candidates))
            if candidates[col] < iou_threshold or not free[col]:
                continue
            free[col] = False
            gk = g_idx[col]
            matches.append(_score_pair(pk, gk, float(ious[row, col]), pred_i[pk], gt_i[gk], variant,
                                       background))
            matched_gt.add(gk)
            matched_pred.add(pk)
    return ImageMatching(
        matches=tuple(matches),
        false_positives=tuple(k for k in range(len(pred_i)) if k not in matched_pred),
        false_negatives=tuple(k for k in range(len(gt_i)) if k not in matched_gt),
    )


def _matching_mask(inst: OcclusionInstance, variant: str) -> np.ndarray:
    return inst.visible if variant == "paper" else inst.amodal


def _iou_matrix(preds: list[np.ndarray], gts: list[np.ndarray]) -> np.ndarray:
    """``(P, G) float64`` plain IoU (0 where both masks are empty)."""
    p = np.stack([m.reshape(-1) for m in preds]).astype(np.float64)
    g = np.stack([m.reshape(-1) for m in gts]).astype(np.float64)
    inter = p @ g.T
    union = p.sum(1)[:, None] + g.sum(1)[None, :] - inter
    out = np.zeros_like(inter)
    np.divide(inter, union, out=out, where=union > 0)
    return out


def _score_pair(
    pk: int, gk: int, match_iou: float, p: OcclusionInstance, g: OcclusionInstance, variant: str,
    background: str = "union_box",
) -> Match:
    empty = 1.0 if variant == "paper" else AUTHORS_EMPTY_IOU
    y0, y1, x0, x1 = _enclosing_box(p.amodal | g.amodal)
    crop = (slice(y0, y1), slice(x0, x1))
    if background == "union_box":
        iou_bg = mask_class_iou(~p.amodal[crop], ~g.amodal[crop], empty=empty)
    else:
        iou_bg = mask_class_iou(_own_box_background(p.amodal), _own_box_background(g.amodal), empty=empty)
    iou_vis = mask_class_iou(p.visible[crop], g.visible[crop], empty=empty)
    iou_occ = mask_class_iou(p.occluded[crop], g.occluded[crop], empty=empty)
    sq = (iou_bg + iou_vis + iou_occ) / 3.0 if variant == "paper" else (iou_vis + iou_occ) / 2.0
    return Match(pk, gk, match_iou, iou_bg, iou_vis, iou_occ, sq)


def _own_box_background(amodal: np.ndarray) -> np.ndarray:
    """``(H, W) bool``: the pixels of ``amodal``'s bounding box outside it (empty if it is)."""
    out = np.zeros_like(amodal)
    if amodal.any():
        y0, y1, x0, x1 = _enclosing_box(amodal)
        out[y0:y1, x0:x1] = ~amodal[y0:y1, x0:x1]
    return out


def _enclosing_box(mask: np.ndarray) -> tuple[int, int, int, int]:
    """``(y0, y1, x0, x1)`` half-open bounding box of a non-empty mask."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


# --- results ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class ClassScores:
    """Scores of one class, as fractions in [0, 1] (counts are ints).

    ``ap`` is the class's visible-mask AP@[.5:.95], None when AP was not computed or the
    class has no GT. ``in_mean``: whether the class enters the means (False only for a class
    without GT in the ``"authors"`` variant).
    """

    class_id: int
    tp: int
    fp: int
    fn: int
    pq: float
    sq: float
    dq: float
    sq_visible: float
    sq_occluded: float
    sq_background: float
    ap: float | None = None
    in_mean: bool = True


@dataclass(frozen=True)
class SummaryScores:
    """Per-class scores and their means over the evaluated classes.

    Attributes:
        variant: ``"paper"`` or ``"authors"``.
        num_images: images evaluated.
        classes: evaluated classes (GT or predictions present), ascending class id.
        mpq, msq, mdq, msq_visible, msq_occluded: means over the ``classes`` with
            ``in_mean`` (0.0 if none).
        map, ap50: visible-mask COCO AP@[.5:.95] and AP@0.5; None when not computed.
        voc_ap50_amodal: the authors' ``map``, VOC AP at IoU 0.5 on amodal masks (the one
            that compares with the paper's mAP); None when not computed.
        background: the background term's region (``"union_box"`` or ``"own_boxes"``).
    """

    variant: str
    num_images: int
    classes: tuple[ClassScores, ...]
    mpq: float
    msq: float
    mdq: float
    msq_visible: float
    msq_occluded: float
    map: float | None = None
    ap50: float | None = None
    voc_ap50_amodal: float | None = None
    background: str = "union_box"

    @property
    def num_classes(self) -> int:
        """Number of evaluated classes."""
        return len(self.classes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict; scores are fractions in [0, 1]."""
        return {
            "variant": self.variant,
            "background": self.background,
            "num_images": self.num_images,
            "num_classes": self.num_classes,
            **{k: getattr(self, k) for k in _SUMMARY_KEYS},
            "classes": [asdict(c) for c in self.classes],
        }

    def table(self, class_names: Mapping[int, str] | None = None) -> str:
        """Per-class table as text, scores in percent, with a mean row."""
        names = class_names or {}
        head = f"{'class':<20} {'PQ':>6} {'SQ':>6} {'DQ':>6} {'SQvis':>6} {'SQocc':>6} " \
               f"{'AP':>6} {'TP':>5} {'FP':>5} {'FN':>5}"
        lines = [head, "-" * len(head)]
        for c in self.classes:
            name = names.get(c.class_id, str(c.class_id))[:20]
            lines.append(
                f"{name:<20} {_pct(c.pq)} {_pct(c.sq)} {_pct(c.dq)} {_pct(c.sq_visible)} "
                f"{_pct(c.sq_occluded)} {_pct(c.ap)} {c.tp:>5} {c.fp:>5} {c.fn:>5}"
            )
        lines.append("-" * len(head))
        lines.append(
            f"{'mean':<20} {_pct(self.mpq)} {_pct(self.msq)} {_pct(self.mdq)} "
            f"{_pct(self.msq_visible)} {_pct(self.msq_occluded)} {_pct(self.map)}"
        )
        return "\n".join(lines)


def _pct(value: float | None) -> str:
    return f"{'-':>6}" if value is None else f"{100.0 * value:6.1f}"


@dataclass(frozen=True)
class EvaluationResult:
    """A whole evaluation.

    Attributes:
        overall: scores from counts accumulated over every image.
        groups: one :class:`SummaryScores` per group key (empty when no image had one).
        group_mean: mean over the groups (with at least one evaluated class) of each summary
            number (``mpq``, ``msq``, ``mdq``, ``msq_visible``, ``msq_occluded`` and, when
            computed, ``map``, ``ap50``), as the authors average over test videos; None when
            there are no groups.
    """

    overall: SummaryScores
    groups: dict[Hashable, SummaryScores] = field(default_factory=dict)
    group_mean: dict[str, float] | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict; group keys become strings."""
        return {
            **self.overall.to_dict(),
            "groups": {str(k): v.to_dict() for k, v in self.groups.items()},
            "group_mean": self.group_mean,
        }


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


@dataclass
class _ImageForAP:
    height: int
    width: int
    gt: list[tuple[int, dict[str, Any]]]  # (class id, visible RLE)
    pred: list[tuple[int, float, dict[str, Any]]]  # (class id, score, visible RLE)
    gt_amodal: list[dict[str, Any]] = field(default_factory=list)  # amodal RLE, one per gt
    pred_amodal: list[dict[str, Any]] = field(default_factory=list)  # amodal RLE, one per pred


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
        self.variant: str = _check_variant(variant)
        self.iou_threshold = _check_iou_threshold(iou_threshold)
        self.background: str = _check_background(background)
        self.compute_ap = bool(compute_ap)
        self._tallies: dict[Hashable, dict[int, _Tally]] = {}  # group -> class -> tally
        self._images: list[tuple[Hashable, _ImageForAP | None]] = []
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
        gt_i, pred_i = _checked_instances(gt, "gt"), _checked_instances(pred, "pred")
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
        self._images.append((group, self._for_ap(gt_i, pred_i) if self.compute_ap else None))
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
            for key in _SUMMARY_KEYS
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
            map_, ap50, per_class_ap = _visible_mask_ap(images)  # type: ignore[arg-type]
            voc = _voc_amodal_ap50(images, self.iou_threshold)  # type: ignore[arg-type]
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

    @staticmethod
    def _for_ap(gt: list[OcclusionInstance], pred: list[OcclusionInstance]) -> _ImageForAP:
        shape = (gt or pred)[0].shape if (gt or pred) else (0, 0)
        return _ImageForAP(
            height=int(shape[0]),
            width=int(shape[1]),
            gt=[(g.class_id, _rle(g.visible)) for g in gt],
            pred=[(p.class_id, p.score, _rle(p.visible)) for p in pred],
            gt_amodal=[_rle(g.amodal) for g in gt],
            pred_amodal=[_rle(p.amodal) for p in pred],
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


# --- mask AP ---------------------------------------------------------------------------------


def _rle(mask: np.ndarray) -> dict[str, Any]:
    return mask_utils.encode(np.asfortranarray(mask, dtype=np.uint8))


def _visible_mask_ap(images: list[_ImageForAP]) -> tuple[float, float, dict[int, float]]:
    """``(AP@[.5:.95], AP50, {class id: AP@[.5:.95]})`` of the visible masks by COCOeval."""
    gt_anns, dt_anns, coco_images = [], [], []
    for image_id, im in enumerate(images, start=1):
        coco_images.append({"id": image_id, "height": im.height, "width": im.width})
        for class_id, rle in im.gt:
            area = float(mask_utils.area(rle))
            gt_anns.append({"id": len(gt_anns) + 1, "image_id": image_id, "category_id": class_id,
                            "segmentation": rle, "area": area,
                            "bbox": list(mask_utils.toBbox(rle)), "iscrowd": 0})
        for class_id, score, rle in im.pred:
            dt_anns.append({"image_id": image_id, "category_id": class_id,
                            "segmentation": rle, "score": score})
    gt_classes = sorted({a["category_id"] for a in gt_anns})
    if not gt_anns:
        return 0.0, 0.0, {}
    if not dt_anns:
        return 0.0, 0.0, {c: 0.0 for c in gt_classes}
    categories = sorted(set(gt_classes) | {a["category_id"] for a in dt_anns})
    with contextlib.redirect_stdout(io.StringIO()):
        coco_gt = COCO()
        coco_gt.dataset = {"images": coco_images, "annotations": gt_anns,
                           "categories": [{"id": c, "name": str(c)} for c in categories]}
        coco_gt.createIndex()
        coco_dt = coco_gt.loadRes(dt_anns)
        ev = COCOeval(coco_gt, coco_dt, iouType="segm")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    # precision: (T iou thresholds, R recall points, K categories, A areas, M max dets)
    precision = ev.eval["precision"][:, :, :, 0, -1]
    per_class: dict[int, float] = {}
    for k, class_id in enumerate(ev.params.catIds):
        p = precision[:, :, k]
        if class_id in gt_classes:
            valid = p[p > -1]
            per_class[int(class_id)] = float(valid.mean()) if valid.size else 0.0
    stats = ev.stats
    return max(float(stats[0]), 0.0), max(float(stats[1]), 0.0), per_class


def _voc_amodal_ap50(images: list[_ImageForAP], iou_threshold: float = 0.5) -> float:
    """The authors' ``map``: mean over classes with GT of the VOC AP of the amodal masks.

    Per class, detections of every image sorted by score (ties keep input order) are matched
    VOC-style at ``iou_threshold``: a detection is a TP when its best-IoU GT (same image and
    class) reaches the threshold and is still free, else an FP. AP is the area under the
    precision envelope over recall (all points). 0.0 when there is no GT at all.
    """
    classes = sorted({c for im in images for c, _ in im.gt})
    if not classes:
        return 0.0
    aps = []
    for class_id in classes:
        num_gt = 0
        scored: list[tuple[float, int, bool]] = []  # (score, order, is TP)
        for im in images:
            gts = [rle for (c, _), rle in zip(im.gt, im.gt_amodal) if c == class_id]
            dets = [(s, rle) for (c, s, _), rle in zip(im.pred, im.pred_amodal) if c == class_id]
            num_gt += len(gts)
            dets.sort(key=lambda d: -d[0])
            if not dets:
                continue
            if gts:
                ious = np.asarray(mask_utils.iou([d[1] for d in dets], gts, [0] * len(gts)), float)
                ious = ious.reshape(len(dets), len(gts))
            taken = np.zeros(len(gts), dtype=bool)
            for row, (score, _) in enumerate(dets):
                tp = False
                if gts:
                    col = int(np.argmax(ious[row]))
                    tp = bool(ious[row, col] >= iou_threshold and not taken[col])
                    taken[col] |= tp
                scored.append((score, len(scored), tp))
        aps.append(_voc_ap(scored, num_gt))
    return float(np.mean(aps))


def _voc_ap(scored: list[tuple[float, int, bool]], num_gt: int) -> float:
    """All-point VOC AP of detections ``(score, order, is TP)`` against ``num_gt`` GT."""
    if not scored:
        return 0.0
    scored.sort(key=lambda d: (-d[0], d[1]))
    tp = np.cumsum([d[2] for d in scored], dtype=np.float64)
    fp = np.cumsum([not d[2] for d in scored], dtype=np.float64)
    recall = np.concatenate([[0.0], tp / num_gt, [1.0]])
    precision = np.concatenate([[0.0], tp / (tp + fp), [0.0]])
    precision = np.maximum.accumulate(precision[::-1])[::-1]
    steps = np.flatnonzero(recall[1:] != recall[:-1])
    return float(np.sum((recall[steps + 1] - recall[steps]) * precision[steps + 1]))


# --- checks ----------------------------------------------------------------------------------


def _check_variant(variant: str) -> str:
    if variant not in _VARIANTS:
        raise InvalidArgumentError(f"variant must be one of {_VARIANTS}, got {variant!r}")
    return variant


def _check_background(background: str) -> str:
    if background not in _BACKGROUNDS:
        raise InvalidArgumentError(f"background must be one of {_BACKGROUNDS}, got {background!r}")
    return background


def _check_iou_threshold(value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
        raise InvalidArgumentError(f"iou_threshold must be a number in (0, 1], got {value!r}")
    if not 0.0 < float(value) <= 1.0:
        raise InvalidArgumentError(f"iou_threshold must be in (0, 1], got {value}")
    return float(value)


def _check_shapes(gt: list[OcclusionInstance], pred: list[OcclusionInstance]) -> None:
    shapes = {inst.shape for inst in (*gt, *pred)}
    if len(shapes) > 1:
        raise InvalidArgumentError(
            f"all masks of one image must have one shape, got {sorted(shapes)}"
        )
