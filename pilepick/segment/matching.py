"""The matching half of the instance occlusion metric: one image's predictions paired with its GT.

The definitions (the paper's and the authors' variants) are in :mod:`pilepick.segment.metrics`;
this module pairs predictions with ground truth (GT) and scores each pair:

* per class, predictions by score, highest first, each matched to a GT of its class at IoU >=
  ``iou_threshold`` on the **visible** masks (``"paper"``, falling back to the best free GT) or
  on the **amodal** masks (``"authors"``, VOC-style: a prediction whose best GT is taken is a
  false positive);
* a pair's SQ term: the mean of its background / visible / occluded IoUs (``"paper"``) or of its
  visible / occluded IoUs (``"authors"``, whose empty-vs-empty IoU is 0.5);
* a GT with no visible pixel (**wholly hidden**) is ignored, as the authors' code drops such
  instances and no annotator could draw one: it is neither a true positive nor a false negative,
  and a prediction on it is no false positive. "On it": matched to it by the authors' amodal
  matching, or, in the paper variant (whose visible matching can never match it), left
  unmatched while covering it at amodal IoU >= the threshold.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from pilepick.core.errors import InvalidArgumentError
from pilepick.core.instance import Instance

__all__ = [
    "AUTHORS_EMPTY_IOU",
    "Background",
    "ImageMatching",
    "Match",
    "Variant",
    "check_background",
    "check_iou_threshold",
    "check_variant",
    "checked_instances",
    "mask_class_iou",
    "match_instances",
    "wholly_hidden",
]

Variant = Literal["paper", "authors"]
_VARIANTS = ("paper", "authors")
Background = Literal["union_box", "own_boxes"]
_BACKGROUNDS = ("union_box", "own_boxes")
#: The authors' mask IoU when both masks are empty (their overlap function's empty-union value).
AUTHORS_EMPTY_IOU = 0.5


def checked_instances(items: Iterable[Any], role: str) -> list[Instance]:
    """``items`` as a list, each an :class:`~pilepick.core.instance.Instance` (the project's one
    instance type, which ``InstanceRecord`` and the ground truth's ``InstanceTruth`` are);
    ``role`` "gt" or "pred". A prediction must have a score."""
    out = list(items)
    for k, item in enumerate(out):
        if not isinstance(item, Instance):
            raise InvalidArgumentError(
                f"{role} instance {k} is a {type(item).__name__}; expected an Instance "
                "(pilepick.core.instance.Instance)"
            )
        if role == "pred" and item.score is None:
            raise InvalidArgumentError(f"pred instance {k} has no score; expected a finite number")
    return out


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
    """The matching of one image.

    Attributes:
        matches: the true positives.
        false_positives: indices of the predictions that are neither matched nor ignored.
        false_negatives: indices of the unmatched GT that have a visible pixel.
        ignored_predictions: indices of the predictions on a **wholly hidden** GT (no visible
            pixel), neither a TP nor an FP: matched to one by the ``"authors"`` variant's amodal
            matching, or, in the ``"paper"`` variant, left unmatched on visible masks while
            covering one of their class at amodal IoU >= the threshold.
        hidden_matches: the first of those predictions on each wholly hidden GT, as a pair
            (what :mod:`pilepick.segment.breakdown` counts as that GT detected).
        hidden_gt: indices of the wholly hidden GT, never a TP or an FN.
    """

    matches: tuple[Match, ...]
    false_positives: tuple[int, ...]
    false_negatives: tuple[int, ...]
    ignored_predictions: tuple[int, ...] = ()
    hidden_matches: tuple[Match, ...] = ()
    hidden_gt: tuple[int, ...] = ()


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
        gt, pred: instances of one image (:class:`~pilepick.core.instance.Instance` s;
            predictions with a score), all with masks of one shape ``(H, W)``. GT without a
            visible pixel are ignored (:func:`wholly_hidden`).
        variant: ``"paper"`` (match on visible with fallback to the best free GT, SQ over
            bg/visible/occluded, empty-vs-empty IoU 1) or ``"authors"`` (the authors' code:
            match on amodal VOC-style, SQ over visible/occluded, empty-vs-empty IoU 0.5).
        iou_threshold: minimum matching IoU, in (0, 1].
        background: the background term's region, ``"union_box"`` or ``"own_boxes"``
            (``"paper"`` only).
    """
    variant = check_variant(variant)
    iou_threshold = check_iou_threshold(iou_threshold)
    background = check_background(background)
    gt_i, pred_i = checked_instances(gt, "gt"), checked_instances(pred, "pred")
    _check_shapes(gt_i, pred_i)
    hidden = {k for k, g in enumerate(gt_i) if wholly_hidden(g)}
    matches: list[Match] = []
    hidden_matches: list[Match] = []
    ignored: set[int] = set()
    for class_id in sorted({g.class_id for g in gt_i} | {p.class_id for p in pred_i}):
        g_idx = [k for k, g in enumerate(gt_i) if g.class_id == class_id]
        p_idx = [k for k, p in enumerate(pred_i) if p.class_id == class_id]
        p_idx.sort(key=lambda k: -pred_i[k].score)  # stable: ties keep input order
        if not g_idx or not p_idx:
            continue
        ious = _iou_matrix([_matching_mask(pred_i[k], variant) for k in p_idx],
                           [_matching_mask(gt_i[k], variant) for k in g_idx])
        is_hidden = np.array([k in hidden for k in g_idx], dtype=bool)
        free = np.ones(len(g_idx), dtype=bool)
        unmatched: list[int] = []  # rows of p_idx
        for row, pk in enumerate(p_idx):
            # paper: best free GT; authors (VOC): best GT, a false positive if already taken
            candidates = np.where(free, ious[row], -1.0) if variant == "paper" else ious[row]
            col = int(np.argmax(candidates))
            if candidates[col] < iou_threshold:
                unmatched.append(row)
                continue
            if is_hidden[col]:  # (authors only: the paper's visible IoU with a hidden GT is 0)
                ignored.add(pk)
            elif not free[col]:
                unmatched.append(row)
                continue
            if free[col]:
                free[col] = False
                pair = _score_pair(pk, g_idx[col], float(ious[row, col]), pred_i[pk], gt_i[g_idx[col]], variant,
                                   background)
                (hidden_matches if is_hidden[col] else matches).append(pair)
        if variant == "paper" and is_hidden.any() and unmatched:
            _claim_hidden(unmatched, p_idx, g_idx, is_hidden, free, pred_i, gt_i, iou_threshold, background,
                          hidden_matches, ignored)
    matched_pred = {m.pred_index for m in matches} | ignored
    matched_gt = {m.gt_index for m in matches} | hidden
    return ImageMatching(
        matches=tuple(matches),
        false_positives=tuple(k for k in range(len(pred_i)) if k not in matched_pred),
        false_negatives=tuple(k for k in range(len(gt_i)) if k not in matched_gt),
        ignored_predictions=tuple(sorted(ignored)),
        hidden_matches=tuple(hidden_matches),
        hidden_gt=tuple(sorted(hidden)),
    )


def _claim_hidden(rows: list[int], p_idx: list[int], g_idx: list[int], is_hidden: np.ndarray, free: np.ndarray,
                  pred_i: list[Instance], gt_i: list[Instance], iou_threshold: float, background: str,
                  hidden_matches: list[Match], ignored: set[int]) -> None:
    """The paper variant's predictions left unmatched on visible masks that cover a wholly hidden
    GT of their class (amodal IoU >= ``iou_threshold``): ignored, and the first on each such GT
    recorded as its match (``hidden_matches``). ``free`` marks the class's GT still unclaimed."""
    cols = np.flatnonzero(is_hidden)
    amodal = _iou_matrix([pred_i[p_idx[r]].amodal for r in rows], [gt_i[g_idx[c]].amodal for c in cols])
    for k, row in enumerate(rows):
        if amodal[k].max() < iou_threshold:
            continue
        pk = p_idx[row]
        ignored.add(pk)
        open_ious = np.where(free[cols], amodal[k], -1.0)
        best = int(np.argmax(open_ious))
        if open_ious[best] >= iou_threshold:
            col = int(cols[best])
            free[col] = False
            hidden_matches.append(_score_pair(pk, g_idx[col], float(amodal[k, best]), pred_i[pk], gt_i[g_idx[col]],
                                              "paper", background))


def wholly_hidden(instance: Instance) -> bool:
    """Whether a GT instance has no visible pixel: the metric ignores it (see the module doc)."""
    return not instance.visible.any()


def _matching_mask(inst: Instance, variant: str) -> np.ndarray:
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
    pk: int, gk: int, match_iou: float, p: Instance, g: Instance, variant: str,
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


# --- checks ---------------------------------------------------------------------------------


def check_variant(variant: str) -> str:
    if variant not in _VARIANTS:
        raise InvalidArgumentError(f"variant must be one of {_VARIANTS}, got {variant!r}")
    return variant


def check_background(background: str) -> str:
    if background not in _BACKGROUNDS:
        raise InvalidArgumentError(f"background must be one of {_BACKGROUNDS}, got {background!r}")
    return background


def check_iou_threshold(value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
        raise InvalidArgumentError(f"iou_threshold must be a number in (0, 1], got {value!r}")
    if not 0.0 < float(value) <= 1.0:
        raise InvalidArgumentError(f"iou_threshold must be in (0, 1], got {value}")
    return float(value)


def _check_shapes(gt: list[Instance], pred: list[Instance]) -> None:
    shapes = {inst.shape for inst in (*gt, *pred)}
    if len(shapes) > 1:
        raise InvalidArgumentError(
            f"all masks of one image must have one shape, got {sorted(shapes)}"
        )
