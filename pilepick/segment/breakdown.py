"""Where a segmenter fails: detection recall by visible fraction, and the occluded-area ratio.

Two breakdowns of one evaluation, from the same matching the PQ uses
(:func:`pilepick.segment.metrics.match_instances`, the chosen variant, IoU >= 0.5, the
detections at or above the PQ score threshold):

* **Recall by visible fraction.** Each ground-truth (GT) instance's true visible fraction is
  ``|visible| / |amodal|``. GT with a visible pixel fall into the bins ``[0, 0.2)``,
  ``[0.2, 0.5)``, ``[0.5, 0.8)`` and ``[0.8, 1]`` (:data:`VISIBLE_BINS`); a bin's recall is the
  share of its GT matched by a prediction, None when the bin is empty.
* **Wholly hidden GT** (no visible pixel, some occluded ones), which the metric ignores, are
  counted apart: how many, and how many a prediction lies on
  (:attr:`~pilepick.segment.matching.ImageMatching.hidden_matches`: matched on amodal masks
  in the ``"authors"`` variant; in the ``"paper"`` one, an otherwise unmatched prediction
  covering it at amodal IoU >= the threshold).
* **Occluded-area ratio.** For every matched pair whose GT has an occluded area > 0:
  ``|predicted occluded| / |true occluded|`` (pixel counts; 1 is the right amount, 0 an
  empty predicted occluded mask). Reported as median, mean, count and the share of pairs
  whose predicted occluded mask is empty; None where there is no such pair.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from pilepick.core.instance import Instance
from pilepick.segment.matching import Variant, match_instances

__all__ = ["VISIBLE_BINS", "DetectionBreakdown", "RecallBin", "detection_breakdown", "visible_bin"]

#: ``(label, low, high)`` of the visible-fraction bins, half-open ``[low, high)`` (the last is closed).
VISIBLE_BINS = (("<20%", 0.0, 0.2), ("20-50%", 0.2, 0.5), ("50-80%", 0.5, 0.8), (">=80%", 0.8, 1.0))


@dataclass(frozen=True)
class RecallBin:
    """One visible-fraction bin: ``num_gt`` GT instances, ``detected`` of them matched;
    ``recall`` a fraction in [0, 1], None when ``num_gt`` is 0."""

    label: str
    low: float
    high: float
    num_gt: int
    detected: int
    recall: float | None


@dataclass(frozen=True)
class DetectionBreakdown:
    """Both breakdowns of one evaluation (see the module docstring).

    Attributes:
        recall_by_visible: the four bins of :data:`VISIBLE_BINS`, in order.
        occluded_ratio_median, occluded_ratio_mean: predicted / true occluded area over the
            matched pairs with a true occluded area > 0; None when there is none.
        occluded_ratio_count: how many such pairs.
        occluded_empty_fraction: share of them whose predicted occluded mask is empty (None
            when there is none).
        hidden_gt, hidden_detected: GT instances with no visible pixel (in no bin), and how
            many of them a prediction lies on.
    """

    recall_by_visible: tuple[RecallBin, ...]
    occluded_ratio_median: float | None
    occluded_ratio_mean: float | None
    occluded_ratio_count: int
    occluded_empty_fraction: float | None
    hidden_gt: int = 0
    hidden_detected: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict (fractions in [0, 1])."""
        return {
            "recall_by_visible": [asdict(b) for b in self.recall_by_visible],
            "occluded_area_ratio": {"median": self.occluded_ratio_median, "mean": self.occluded_ratio_mean,
                                    "count": self.occluded_ratio_count,
                                    "empty_fraction": self.occluded_empty_fraction},
            "wholly_hidden": {"num_gt": self.hidden_gt, "detected": self.hidden_detected},
        }

    def table(self) -> str:
        """Both breakdowns as text, recall in percent."""
        lines = ["detection recall by true visible fraction:"]
        for b in self.recall_by_visible:
            recall = "-" if b.recall is None else f"{100.0 * b.recall:.1f} %"
            lines.append(f"  {b.label:>7}  {recall:>8}  ({b.detected} of {b.num_gt})")
        if self.hidden_gt:
            lines.append(f"  wholly hidden (ignored by the metric): {self.hidden_detected} of {self.hidden_gt} "
                         "with a prediction on them")
        if self.occluded_ratio_count:
            lines.append(
                f"predicted / true occluded area over {self.occluded_ratio_count} matched occluded "
                f"instances: median {self.occluded_ratio_median:.2f}, mean {self.occluded_ratio_mean:.2f}, "
                f"empty {100.0 * (self.occluded_empty_fraction or 0.0):.1f} %")
        else:
            lines.append("predicted / true occluded area: no matched instance with a true occluded area")
        return "\n".join(lines)


def visible_bin(fraction: float) -> int:
    """Index into :data:`VISIBLE_BINS` of a visible fraction in [0, 1] (1.0 falls in the last bin)."""
    for k, (_, low, high) in enumerate(VISIBLE_BINS):
        if low <= fraction < high:
            return k
    return len(VISIBLE_BINS) - 1  # fraction 1.0


def detection_breakdown(images: Sequence[tuple[Sequence[Any], Sequence[Any]]], *,
                        variant: Variant = "paper", iou_threshold: float = 0.5) -> DetectionBreakdown:
    """Both breakdowns over ``(gt, pred)`` pairs, one per image.

    Args:
        images: each image's GT and the predictions to count (already cut at the PQ score
            threshold), :class:`~pilepick.segment.metrics.Instance` s.
        variant, iou_threshold: the matching, as in :func:`~pilepick.segment.metrics.match_instances`.
    """
    num_gt = [0] * len(VISIBLE_BINS)
    detected = [0] * len(VISIBLE_BINS)
    ratios: list[float] = []
    hidden = hidden_detected = 0
    for gt, pred in images:
        gt_i: list[Instance] = list(gt)
        pred_i = list(pred)
        matching = match_instances(gt_i, pred_i, variant=variant, iou_threshold=iou_threshold)
        matched = {m.gt_index: m.pred_index for m in matching.matches}
        hidden += sum(1 for k in matching.hidden_gt if gt_i[k].occluded.any())
        hidden_detected += sum(1 for m in matching.hidden_matches if gt_i[m.gt_index].occluded.any())
        for k, g in enumerate(gt_i):
            seen = int(np.count_nonzero(g.visible))
            if seen == 0:
                continue
            b = visible_bin(seen / int(np.count_nonzero(g.amodal)))
            num_gt[b] += 1
            detected[b] += k in matched
            true_occluded = int(np.count_nonzero(g.occluded))
            if k in matched and true_occluded:
                ratios.append(int(np.count_nonzero(pred_i[matched[k]].occluded)) / true_occluded)
    bins = tuple(RecallBin(label, low, high, n, d, d / n if n else None)
                 for (label, low, high), n, d in zip(VISIBLE_BINS, num_gt, detected))
    if not ratios:
        return DetectionBreakdown(bins, None, None, 0, None, hidden, hidden_detected)
    values = np.asarray(ratios)
    return DetectionBreakdown(bins, float(np.median(values)), float(values.mean()), len(ratios),
                              float(np.mean(values == 0.0)), hidden, hidden_detected)
