"""The instance occlusion metric's AP numbers: COCO mask AP of the visible masks, VOC AP50 of the amodal ones.

Definitions in :mod:`pilepick.segment.metrics`. Both leave the wholly hidden GT (no visible
pixel) out, as the PQ does.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pycocotools import mask as mask_utils
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

from pilepick.core.instance import Instance
from pilepick.segment.matching import wholly_hidden

__all__ = ["ImageForAP", "visible_mask_ap", "voc_amodal_ap50"]


@dataclass
class ImageForAP:
    """One image's GT and predictions as COCO RLE masks, for the AP computations.

    Wholly hidden GT (no visible pixel) are listed with ``gt_ignored`` True: visible-mask AP
    leaves them out, and the amodal VOC AP ignores the detections whose best GT they are.
    The predictions on them that the PQ matching ignored are left out of both.
    """

    height: int
    width: int
    gt: list[tuple[int, dict[str, Any]]]  # (class id, visible RLE)
    pred: list[tuple[int, float, dict[str, Any]]]  # (class id, score, visible RLE)
    gt_amodal: list[dict[str, Any]] = field(default_factory=list)  # amodal RLE, one per gt
    pred_amodal: list[dict[str, Any]] = field(default_factory=list)  # amodal RLE, one per pred
    gt_ignored: list[bool] = field(default_factory=list)  # one per gt: no visible pixel

    @classmethod
    def of(cls, gt: Sequence[Instance], pred: Sequence[Instance], ignored_predictions: Sequence[int] = ()
           ) -> ImageForAP:
        """The RLE form of one image's validated instances (masks of one shape), without the
        predictions the PQ matching ignored (on a wholly hidden GT:
        :attr:`~pilepick.segment.matching.ImageMatching.ignored_predictions`)."""
        shape = (gt or pred)[0].shape if (gt or pred) else (0, 0)
        skip = set(ignored_predictions)
        pred = [p for k, p in enumerate(pred) if k not in skip]
        return cls(
            height=int(shape[0]),
            width=int(shape[1]),
            gt=[(g.class_id, _rle(g.visible)) for g in gt],
            pred=[(p.class_id, p.score, _rle(p.visible)) for p in pred],
            gt_amodal=[_rle(g.amodal) for g in gt],
            pred_amodal=[_rle(p.amodal) for p in pred],
            gt_ignored=[wholly_hidden(g) for g in gt],
        )

    def ignored(self, k: int) -> bool:
        """Whether GT ``k`` is ignored (lists made without ``gt_ignored`` ignore none)."""
        return bool(self.gt_ignored[k]) if self.gt_ignored else False


def _rle(mask: np.ndarray) -> dict[str, Any]:
    return mask_utils.encode(np.asfortranarray(mask, dtype=np.uint8))


def visible_mask_ap(images: list[ImageForAP]) -> tuple[float, float, dict[int, float]]:
    """``(AP@[.5:.95], AP50, {class id: AP@[.5:.95]})`` of the visible masks by COCOeval
    (wholly hidden GT left out)."""
    gt_anns, dt_anns, coco_images = [], [], []
    for image_id, im in enumerate(images, start=1):
        coco_images.append({"id": image_id, "height": im.height, "width": im.width})
        for k, (class_id, rle) in enumerate(im.gt):
            if im.ignored(k):  # an empty visible mask: no detection can match it
                continue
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


def voc_amodal_ap50(images: list[ImageForAP], iou_threshold: float = 0.5) -> float:
    """The authors' ``map``: mean over classes with GT of the VOC AP of the amodal masks.

    Per class, detections of every image sorted by score (ties keep input order) are matched
    VOC-style at ``iou_threshold``: a detection is a TP when its best-IoU GT (same image and
    class) reaches the threshold and is still free, else an FP; one whose best GT reaching the
    threshold is wholly hidden is neither (and wholly hidden GT are not counted). AP is the area under the
    precision envelope over recall (all points). 0.0 when there is no GT at all.
    """
    classes = sorted({c for im in images for k, (c, _) in enumerate(im.gt) if not im.ignored(k)})
    if not classes:
        return 0.0
    aps = []
    for class_id in classes:
        num_gt = 0
        scored: list[tuple[float, int, bool]] = []  # (score, order, is TP)
        for im in images:
            members = [k for k, (c, _) in enumerate(im.gt) if c == class_id]
            gts = [im.gt_amodal[k] for k in members]
            ignored = np.array([im.ignored(k) for k in members], dtype=bool)
            dets = [(s, rle) for (c, s, _), rle in zip(im.pred, im.pred_amodal) if c == class_id]
            num_gt += int(np.count_nonzero(~ignored))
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
                    if ignored[col] and ious[row, col] >= iou_threshold:
                        continue  # on a wholly hidden GT: neither a TP nor an FP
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
