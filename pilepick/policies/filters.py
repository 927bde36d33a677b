"""The authors' clean-up of predicted instances before planning (an option of every policy).

Their picking node keeps an instance only if its visible ratio (visible / amodal area) is above
0.1, and of two instances whose visible masks overlap with IoU above 0.5 keeps one. Here the
target's class is never dropped by either rule (a searcher keeps any sign of its target), and of
two duplicates the target's class, then the higher score, wins.
"""

from __future__ import annotations

import numpy as np

from pilepick.perception.base import Perceived

__all__ = ["DUPLICATE_IOU", "MIN_VISIBLE_RATIO", "authors_filter"]

#: Instances whose visible ratio is at most this are dropped (authors' code).
MIN_VISIBLE_RATIO = 0.1
#: Two instances whose visible masks have an IoU above this are duplicates (authors' code).
DUPLICATE_IOU = 0.5


def authors_filter(perceived: Perceived, target_class: int, min_visible_ratio: float = MIN_VISIBLE_RATIO,
                   duplicate_iou: float = DUPLICATE_IOU) -> list[int]:
    """Indices of ``perceived.instances`` the authors' rules keep (see the module docstring), in
    their original order."""
    instances = perceived.instances
    is_target = [inst.class_id == target_class for inst in instances]
    keep = []
    for k, inst in enumerate(instances):
        visible_ratio = 1.0 - inst.occlusion_ratio if inst.visible.any() else 0.0
        if is_target[k] or visible_ratio > min_visible_ratio:
            keep.append(k)
    # the better of two duplicates first: the target's class, then the higher score
    order = sorted(keep, key=lambda k: (not is_target[k], -float(instances[k].score or 0.0), k))
    chosen: list[int] = []
    for k in order:
        if all(_iou(instances[k].visible, instances[j].visible) <= duplicate_iou for j in chosen):
            chosen.append(k)
    return sorted(chosen)


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = int(np.count_nonzero(a | b))
    return int(np.count_nonzero(a & b)) / union if union else 0.0
