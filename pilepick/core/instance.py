"""The one in-memory instance: class id, visible and occluded masks, and a score where predicted.

Masks are in the visible + occluded convention (the occluded mask is the hidden part of the
silhouette, disjoint from the visible one); the amodal mask is derived. The on-disk format stores
amodal + visible masks: :class:`pilepick.data.records.InstanceRecord` converts at the file boundary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pilepick.core.checks import as_binary_mask
from pilepick.core.errors import InvalidArgumentError

__all__ = ["Instance"]


@dataclass(frozen=True, eq=False)
class Instance:
    """One ground-truth or predicted instance in one image (H x W pixels), validated on creation.

    Attributes:
        class_id: class id, an int >= 1.
        visible: ``(H, W) bool`` visible mask.
        occluded: ``(H, W) bool`` occluded (hidden) mask, disjoint from ``visible``.
        score: confidence used to order predictions; any finite float (1.0 for ground truth), or
            None for an instance without one (ground truth read from an annotation file).

    Raises:
        InvalidArgumentError: a class id that is not an int >= 1, a score that is not a finite
            number (or None),
            masks that are not binary ``(H, W)`` arrays of one shape, or a pixel both visible
            and occluded; the message names the bad value.
    """

    class_id: int
    visible: np.ndarray
    occluded: np.ndarray
    score: float | None = 1.0

    def __post_init__(self) -> None:
        if isinstance(self.class_id, (bool, np.bool_)) or not isinstance(self.class_id, (int, np.integer)):
            raise InvalidArgumentError(f"class_id must be an int >= 1, got {self.class_id!r}")
        if self.class_id < 1:
            raise InvalidArgumentError(f"class_id must be >= 1, got {self.class_id}")
        score = _check_score(self.score)
        visible = as_binary_mask("visible", self.visible)
        occluded = as_binary_mask("occluded", self.occluded)
        if visible.shape != occluded.shape:
            raise InvalidArgumentError(
                f"visible {visible.shape} and occluded {occluded.shape} masks must have the same shape")
        both = int(np.count_nonzero(visible & occluded))
        if both:
            raise InvalidArgumentError(f"{both} pixels are both visible and occluded; expected disjoint masks")
        object.__setattr__(self, "class_id", int(self.class_id))
        object.__setattr__(self, "score", score)
        object.__setattr__(self, "visible", visible)
        object.__setattr__(self, "occluded", occluded)

    @property
    def amodal(self) -> np.ndarray:
        """``(H, W) bool`` whole silhouette, ``visible | occluded``."""
        return self.visible | self.occluded

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the masks."""
        return (int(self.visible.shape[0]), int(self.visible.shape[1]))

    @property
    def occlusion_ratio(self) -> float:
        """Occluded pixels over amodal pixels, in [0, 1] (0 for an empty mask)."""
        area = int(np.count_nonzero(self.amodal))
        return int(np.count_nonzero(self.occluded)) / area if area else 0.0


def _check_score(score: object) -> float | None:
    """``score`` as a float (None stays None); InvalidArgumentError for a non-number or non-finite value."""
    if score is None:
        return None
    if isinstance(score, (bool, np.bool_)) or not isinstance(score, (int, float, np.integer, np.floating)):
        raise InvalidArgumentError(f"score must be a finite number or None, got {score!r}")
    if not math.isfinite(float(score)):
        raise InvalidArgumentError(f"score must be finite, got {score!r}")
    return float(score)
