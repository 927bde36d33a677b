"""The instance occlusion metric's results: per-class scores, their means, and a whole evaluation.

Every score is a fraction in [0, 1] (tables print percent); the definitions are in
:mod:`pilepick.segment.metrics`.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["SUMMARY_KEYS", "ClassScores", "EvaluationResult", "SummaryScores"]

#: The summary numbers of :class:`SummaryScores`, in the order results files list them.
SUMMARY_KEYS = ("mpq", "msq", "mdq", "msq_visible", "msq_occluded", "map", "ap50", "voc_ap50_amodal")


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
            **{k: getattr(self, k) for k in SUMMARY_KEYS},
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
