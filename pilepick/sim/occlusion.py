"""Occlusion status of a set of instances, computed from their masks alone.

This is the single place where occlusion relations are derived. It takes only
per-instance visible and occluded masks, so it runs unchanged on simulator
ground truth and on a network's predictions.

The stacking order follows the paper's pixel-wise rule: at a pixel where
instance ``j`` is visible and instance ``i`` is occluded, ``j`` lies on top of
``i``. Summing such pixels gives ``overlap[j, i]``; dividing by the amodal area of
``i`` gives the inter-instance occlusion ratio ``r(j over i)``, and ``j`` is said to
occlude ``i`` when that ratio reaches ``inter_threshold``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from pilepick.core.checks import as_binary_mask, check_threshold  # check_threshold: also importable from here
from pilepick.core.errors import InvalidArgumentError

__all__ = [
    "DEFAULT_INTER_THRESHOLD",
    "DEFAULT_OCCLUDED_THRESHOLD",
    "OcclusionStatus",
    "occlusion_status",
]

#: Paper: inter-instance occlusion ratio above which "the instance is occluded by the other".
DEFAULT_INTER_THRESHOLD = 0.1
#: Paper (demo): occlusion ratio above which an instance counts as occluded.
#: The authors' released code uses 0.1 for the target's occlusion ratio instead.
DEFAULT_OCCLUDED_THRESHOLD = 0.3


@dataclass(frozen=True)
class OcclusionStatus:
    """Occlusion areas, ratios and the "who is on top of whom" graph of N instances.

    Attributes:
        visible_area: ``(N,) int64`` visible pixel count per instance.
        occluded_area: ``(N,) int64`` occluded pixel count per instance.
        amodal_area: ``(N,) int64`` ``visible_area + occluded_area``.
        occlusion_ratio: ``(N,) float64`` ``occluded_area / amodal_area``; 0 where
            the amodal mask is empty.
        overlap: ``(N, N) int64``; ``overlap[j, i] = |visible_j & occluded_i|``, the
            pixels where ``j`` is seen on top of ``i``. The diagonal is 0.
        inter_ratio: ``(N, N) float64``; ``r(j over i) = overlap[j, i] /
            amodal_area[i]`` (0 where ``amodal_area[i]`` is 0), in ``[0, 1]``.
        occludes: ``(N, N) bool``; edge ``j -> i`` ("j occludes i") where
            ``overlap[j, i] > 0`` and ``inter_ratio[j, i] >= inter_threshold``.
            The diagonal is False. Cycles are possible (j over i in one region,
            i over j in another).
        inter_threshold: threshold on ``inter_ratio`` for an edge, in ``[0, 1]``.
        occluded_threshold: threshold on ``occlusion_ratio`` for
            :meth:`is_occluded`, in ``[0, 1]``.
    """

    visible_area: np.ndarray
    occluded_area: np.ndarray
    amodal_area: np.ndarray
    occlusion_ratio: np.ndarray
    overlap: np.ndarray
    inter_ratio: np.ndarray
    occludes: np.ndarray
    inter_threshold: float
    occluded_threshold: float

    @property
    def num_instances(self) -> int:
        """Number of instances N."""
        return int(self.visible_area.shape[0])

    def __len__(self) -> int:
        return self.num_instances

    def _check_index(self, i: int) -> int:
        n = self.num_instances
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
            raise InvalidArgumentError(f"instance index must be an int, got {i!r}")
        if not 0 <= int(i) < n:
            raise InvalidArgumentError(f"instance index {i} is out of range for {n} instances")
        return int(i)

    def occluders(self, i: int) -> list[int]:
        """Instances ``j`` with an edge ``j -> i``, sorted by ``inter_ratio[j, i]`` descending.

        Ties are broken by ascending index so the order is deterministic.
        """
        i = self._check_index(i)
        js = np.flatnonzero(self.occludes[:, i])
        # lexsort sorts by the last key first: ratio descending, then index ascending.
        order = np.lexsort((js, -self.inter_ratio[js, i]))
        return [int(j) for j in js[order]]

    def is_occluded(self, i: int) -> bool:
        """Whether instance ``i`` counts as occluded.

        True when it has occluded pixels and ``occlusion_ratio[i] >=
        occluded_threshold`` (so an instance with nothing hidden is never occluded,
        even at threshold 0).
        """
        i = self._check_index(i)
        return bool(
            self.occluded_area[i] > 0 and self.occlusion_ratio[i] >= self.occluded_threshold
        )

    def ancestors(self, i: int, max_depth: int | None = None) -> list[int]:
        """Every instance that occludes ``i`` directly or transitively.

        Breadth-first over incoming edges: the direct occluders first (in
        :meth:`occluders` order), then theirs, and so on. Each instance appears at
        most once and ``i`` itself never appears, even on a cycle.

        Args:
            i: instance index.
            max_depth: how many levels to follow; 1 gives the direct occluders,
                0 gives ``[]``, None follows the graph to its end.
        """
        i = self._check_index(i)
        if max_depth is not None:
            if isinstance(max_depth, bool) or not isinstance(max_depth, (int, np.integer)):
                raise InvalidArgumentError(f"max_depth must be an int or None, got {max_depth!r}")
            if max_depth < 0:
                raise InvalidArgumentError(f"max_depth must be >= 0 or None, got {max_depth}")
        seen = {i}
        result: list[int] = []
        frontier: deque[tuple[int, int]] = deque([(i, 0)])
        while frontier:
            node, depth = frontier.popleft()
            if max_depth is not None and depth >= max_depth:
                continue
            for j in self.occluders(node):
                if j not in seen:
                    seen.add(j)
                    result.append(j)
                    frontier.append((j, depth + 1))
        return result

    def on_top_of(self) -> list[tuple[int, int, int]]:
        """``(upper j, lower i, pixel count)`` for every ``overlap[j, i] > 0``.

        Sorted by pixel count descending, then by ``(j, i)`` ascending. Unlike
        :attr:`occludes`, no threshold is applied.
        """
        js, is_ = np.nonzero(self.overlap)
        counts = self.overlap[js, is_]
        order = np.lexsort((is_, js, -counts))
        return [(int(js[k]), int(is_[k]), int(counts[k])) for k in order]

    def top_level(self) -> list[int]:
        """Instances occluded by nobody (no incoming edge), in ascending index order."""
        return [int(i) for i in np.flatnonzero(~self.occludes.any(axis=0))]

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable copy: arrays become (nested) lists, thresholds floats."""
        return {
            "visible_area": self.visible_area.tolist(),
            "occluded_area": self.occluded_area.tolist(),
            "amodal_area": self.amodal_area.tolist(),
            "occlusion_ratio": self.occlusion_ratio.tolist(),
            "overlap": self.overlap.tolist(),
            "inter_ratio": self.inter_ratio.tolist(),
            "occludes": self.occludes.tolist(),
            "inter_threshold": float(self.inter_threshold),
            "occluded_threshold": float(self.occluded_threshold),
        }


def occlusion_status(
    visible: np.ndarray,
    occluded: np.ndarray,
    *,
    inter_threshold: float = DEFAULT_INTER_THRESHOLD,
    occluded_threshold: float = DEFAULT_OCCLUDED_THRESHOLD,
) -> OcclusionStatus:
    """Compute the occlusion status of N instances from their masks.

    Args:
        visible: ``(N, H, W)`` visible masks. bool, or any integer/float dtype whose
            values are all 0 or 1.
        occluded: ``(N, H, W)`` occluded (hidden) masks, same shape and rules.
            A pixel may not be both visible and occluded for the same instance;
            masks of different instances may overlap freely.
        inter_threshold: inter-instance occlusion ratio ``r(j over i)`` at or above
            which ``j`` occludes ``i``; in ``[0, 1]``. Default 0.1 (paper).
        occluded_threshold: occlusion ratio at or above which an instance is
            occluded (:meth:`OcclusionStatus.is_occluded`); in ``[0, 1]``.
            Default 0.3 follows the paper's demo; the authors' released code uses
            0.1 for the target's occlusion ratio, reachable through this parameter.

    Returns:
        The :class:`OcclusionStatus`. N = 0 gives ``(0,)`` and ``(0, 0)`` arrays.

    Raises:
        InvalidArgumentError: wrong ndim, mismatched shapes, non-binary values, a
            pixel both visible and occluded for one instance, or a threshold
            outside ``[0, 1]``.

    Pixel counts are exact integers (bit-packed popcounts, no float arithmetic).
    """
    inter_threshold = check_threshold("inter_threshold", inter_threshold)
    occluded_threshold = check_threshold("occluded_threshold", occluded_threshold)
    vis = as_binary_mask("visible", visible, ndim=3, allow_float=True)
    occ = as_binary_mask("occluded", occluded, ndim=3, allow_float=True)
    if vis.shape != occ.shape:
        raise InvalidArgumentError(
            f"visible and occluded masks must have the same shape, got {vis.shape} and {occ.shape}"
        )
    n, height, width = vis.shape
    vis_bits = _pack_rows(vis.reshape(n, height * width))
    occ_bits = _pack_rows(occ.reshape(n, height * width))

    both = (vis_bits & occ_bits).any(axis=1)
    if both.any():
        bad = int(np.flatnonzero(both)[0])
        raise InvalidArgumentError(
            f"instance {bad} has pixels that are both visible and occluded; "
            "expected disjoint visible and occluded masks per instance"
        )

    visible_area = _popcount_rows(vis_bits)
    occluded_area = _popcount_rows(occ_bits)
    amodal_area = visible_area + occluded_area
    overlap = _pairwise_overlap(vis_bits, occ_bits)

    occlusion_ratio = _safe_ratio(occluded_area, amodal_area)
    inter_ratio = _safe_ratio(overlap, amodal_area[None, :])
    occludes = (overlap > 0) & (inter_ratio >= inter_threshold)
    np.fill_diagonal(occludes, False)

    arrays = (visible_area, occluded_area, amodal_area, occlusion_ratio, overlap, inter_ratio)
    for array in (*arrays, occludes):
        array.flags.writeable = False  # the status is frozen; so are its arrays
    return OcclusionStatus(
        visible_area=visible_area,
        occluded_area=occluded_area,
        amodal_area=amodal_area,
        occlusion_ratio=occlusion_ratio,
        overlap=overlap,
        inter_ratio=inter_ratio,
        occludes=occludes,
        inter_threshold=inter_threshold,
        occluded_threshold=occluded_threshold,
    )


def _pack_rows(rows: np.ndarray) -> np.ndarray:
    """Pack ``(N, P) bool`` rows into ``(N, ceil(P / 64)) uint64`` bit words (zero padded)."""
    packed = np.packbits(rows, axis=1)
    pad = (-packed.shape[1]) % 8
    if pad:
        packed = np.pad(packed, ((0, 0), (0, pad)))
    return np.ascontiguousarray(packed).view(np.uint64)


def _popcount_rows(bits: np.ndarray) -> np.ndarray:
    """``(N, K) uint64`` -> ``(N,) int64`` number of set bits per row."""
    return np.bitwise_count(bits).sum(axis=1, dtype=np.int64)


def _pairwise_overlap(vis_bits: np.ndarray, occ_bits: np.ndarray) -> np.ndarray:
    """``overlap[j, i] = popcount(vis_bits[j] & occ_bits[i])`` as ``(N, N) int64``.

    One row at a time keeps memory at ``O(N * K)`` instead of ``O(N^2 * K)``.
    """
    n = vis_bits.shape[0]
    overlap = np.zeros((n, n), dtype=np.int64)
    for j in range(n):
        overlap[j] = _popcount_rows(vis_bits[j] & occ_bits)
    return overlap


def _safe_ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """``num / den`` as float64, 0 where ``den`` is 0 (broadcasting)."""
    num, den = np.broadcast_arrays(num, den)
    out = np.zeros(num.shape, dtype=np.float64)
    np.divide(num, den, out=out, where=den > 0)
    return out
