"""Tests for pilepick.sim.occlusion."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from pilepick.core.errors import InvalidArgumentError
from pilepick.sim.occlusion import OcclusionStatus, occlusion_status

H, W = 20, 30


def _masks(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros((n, H, W), bool), np.zeros((n, H, W), bool)


def _two_squares() -> OcclusionStatus:
    """A (10x10 at rows 0-9, cols 0-9) lies on top of B's 10x10 square shifted by 5 columns."""
    vis, occ = _masks(2)
    vis[0, 0:10, 0:10] = True  # A fully visible
    b_amodal = np.zeros((H, W), bool)
    b_amodal[0:10, 5:15] = True
    occ[1] = b_amodal & vis[0]  # 10x5 hidden under A
    vis[1] = b_amodal & ~vis[0]
    return occlusion_status(vis, occ)


def test_two_squares() -> None:
    st = _two_squares()
    assert st.visible_area.tolist() == [100, 50]
    assert st.occluded_area.tolist() == [0, 50]
    assert st.amodal_area.tolist() == [100, 100]
    assert st.occlusion_ratio.tolist() == [0.0, 0.5]
    assert st.overlap.tolist() == [[0, 50], [0, 0]]
    assert st.inter_ratio.tolist() == [[0.0, 0.5], [0.0, 0.0]]
    assert st.occludes.tolist() == [[False, True], [False, False]]
    assert st.occluders(1) == [0] and st.occluders(0) == []
    assert not st.is_occluded(0) and st.is_occluded(1)
    assert st.on_top_of() == [(0, 1, 50)]
    assert st.top_level() == [0]
    assert st.ancestors(1) == [0] and st.ancestors(0) == []
    assert len(st) == st.num_instances == 2
    for name in ("visible_area", "occluded_area", "amodal_area", "overlap"):
        assert getattr(st, name).dtype == np.int64
    assert st.occlusion_ratio.dtype == st.inter_ratio.dtype == np.float64
    assert st.occludes.dtype == np.bool_


def test_arrays_are_read_only() -> None:
    st = _two_squares()
    with pytest.raises(ValueError):
        st.overlap[0, 0] = 1


def _chain() -> OcclusionStatus:
    """A over B over C, in disjoint stripes; C is also slightly under A."""
    vis, occ = _masks(3)
    vis[0, 0:5, :] = True  # A
    occ[1, 0:5, 0:10] = True  # B hidden under A: 50 px
    vis[1, 5:10, :] = True  # B visible: 150 px
    occ[2, 5:10, 0:20] = True  # C hidden under B: 100 px
    occ[2, 0:5, 20:22] = True  # C hidden under A: 10 px
    vis[2, 10:20, :] = True  # C visible: 300 px
    return occlusion_status(vis, occ)


def test_chain() -> None:
    st = _chain()
    assert st.overlap.tolist() == [[0, 50, 10], [0, 0, 100], [0, 0, 0]]
    assert st.amodal_area.tolist() == [150, 200, 410]
    # A over C: 10 / 410 < 0.1, so no direct edge; B over C: 100 / 410 >= 0.1.
    assert st.occludes.tolist() == [[False, True, False], [False, False, True], [False] * 3]
    assert st.occluders(2) == [1]
    assert st.ancestors(2) == [1, 0]
    assert st.ancestors(2, max_depth=1) == [1]
    assert st.ancestors(2, max_depth=2) == [1, 0]
    assert st.ancestors(2, max_depth=0) == []
    assert st.top_level() == [0]
    assert st.on_top_of() == [(1, 2, 100), (0, 1, 50), (0, 2, 10)]


def test_cycle_from_two_regions() -> None:
    vis, occ = _masks(2)
    vis[0, 0:5, 0:10] = True
    occ[1, 0:5, 0:10] = True  # A over B on the left
    vis[1, 0:5, 10:20] = True
    occ[0, 0:5, 10:20] = True  # B over A on the right
    st = occlusion_status(vis, occ)
    assert st.occludes.tolist() == [[False, True], [True, False]]
    assert st.ancestors(0) == [1]
    assert st.ancestors(1) == [0]
    assert st.top_level() == []


def test_longer_cycle_is_handled() -> None:
    occludes = np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]], bool)  # 0->1->2->0
    st = _status_from_graph(occludes)
    assert st.ancestors(0) == [2, 1]
    assert st.ancestors(0, max_depth=1) == [2]


def _status_from_graph(occludes: np.ndarray) -> OcclusionStatus:
    n = occludes.shape[0]
    ratio = occludes.astype(np.float64) * 0.5
    zeros = np.zeros(n, np.int64)
    return OcclusionStatus(
        visible_area=zeros,
        occluded_area=zeros,
        amodal_area=zeros,
        occlusion_ratio=zeros.astype(np.float64),
        overlap=occludes.astype(np.int64),
        inter_ratio=ratio,
        occludes=occludes,
        inter_threshold=0.1,
        occluded_threshold=0.3,
    )


def test_occluders_sorted_by_ratio_then_index() -> None:
    vis, occ = _masks(4)
    occ[3, 0:4, :] = True
    vis[0, 0:1, :] = True  # 30 px over 3
    vis[1, 1:3, :] = True  # 60 px over 3
    vis[2, 3:4, :] = True  # 30 px over 3
    vis[3, 4:10, :] = True
    st = occlusion_status(vis, occ)
    assert st.occluders(3) == [1, 0, 2]
    assert st.ancestors(3) == [1, 0, 2]


def test_no_instances() -> None:
    empty = np.zeros((0, H, W), bool)
    st = occlusion_status(empty, empty)
    assert st.visible_area.shape == (0,) and st.occlusion_ratio.shape == (0,)
    assert st.overlap.shape == (0, 0) and st.inter_ratio.shape == (0, 0)
    assert st.occludes.shape == (0, 0)
    assert st.on_top_of() == [] and st.top_level() == []
    assert st.to_dict()["overlap"] == []
    with pytest.raises(InvalidArgumentError, match="0 instances"):
        st.occluders(0)


def test_empty_amodal_mask() -> None:
    vis, occ = _masks(2)
    vis[0, 0:5, 0:5] = True
    st = occlusion_status(vis, occ)
    assert st.amodal_area.tolist() == [25, 0]
    assert st.occlusion_ratio.tolist() == [0.0, 0.0]
    assert np.all(st.inter_ratio == 0)
    assert not st.is_occluded(1)
    assert st.top_level() == [0, 1]
    assert not occlusion_status(vis, occ, occluded_threshold=0.0).is_occluded(1)


def test_thresholds_are_inclusive() -> None:
    # B's amodal area is 100 px, of which 10 lie under A: r(A over B) = 0.1 exactly.
    vis, occ = _masks(2)
    vis[0, 0:1, 0:10] = True
    occ[1, 0:1, 0:10] = True
    vis[1, 1:10, 0:10] = True
    st = occlusion_status(vis, occ)
    assert st.inter_ratio[0, 1] == 0.1
    assert st.occludes[0, 1]
    assert st.occlusion_ratio[1] == 0.1
    assert not st.is_occluded(1)  # default occluded threshold 0.3
    assert occlusion_status(vis, occ, occluded_threshold=0.1).is_occluded(1)
    assert not occlusion_status(vis, occ, inter_threshold=0.11).occludes[0, 1]
    # Threshold 0 still needs at least one overlapping pixel for an edge.
    assert not occlusion_status(vis, occ, inter_threshold=0.0).occludes[1, 0]
    assert occlusion_status(vis, occ, inter_threshold=1.0).occludes.sum() == 0


def test_defaults() -> None:
    st = _two_squares()
    assert st.inter_threshold == 0.1 and st.occluded_threshold == 0.3


def test_to_dict_is_json_serialisable() -> None:
    st = _chain()
    d = json.loads(json.dumps(st.to_dict()))
    assert d["overlap"] == st.overlap.tolist()
    assert d["occludes"][1][2] is True
    assert d["inter_threshold"] == 0.1 and d["occluded_threshold"] == 0.3


def test_accepts_integer_and_float_binary_masks() -> None:
    st = _two_squares()
    vis, occ = _masks(2)
    vis[0, 0:10, 0:10] = True
    b = np.zeros((H, W), bool)
    b[0:10, 5:15] = True
    occ[1] = b & vis[0]
    vis[1] = b & ~vis[0]
    for dtype in (np.uint8, np.int32, np.int64, np.float32):
        other = occlusion_status(vis.astype(dtype), occ.astype(dtype))
        assert np.array_equal(other.overlap, st.overlap)
        assert np.array_equal(other.occludes, st.occludes)


def _random_label_masks(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Disjoint visible masks from a label map; random occluded masks outside each's own."""
    labels = rng.integers(0, n + 1, size=(H, W))
    vis = np.stack([labels == k + 1 for k in range(n)])
    occ = (rng.random((n, H, W)) < 0.3) & ~vis
    return vis, occ


@pytest.mark.parametrize("seed", range(10))
def test_invariants_on_random_masks(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 8))
    vis, occ = _random_label_masks(rng, n)
    st = occlusion_status(vis, occ, inter_threshold=float(rng.random()))
    assert np.all((st.inter_ratio >= 0) & (st.inter_ratio <= 1))
    assert np.all((st.occlusion_ratio >= 0) & (st.occlusion_ratio <= 1))
    assert np.array_equal(st.amodal_area, (vis | occ).sum(axis=(1, 2)))
    # Visible masks are disjoint, so each occluded pixel is under at most one instance.
    assert np.all(st.overlap.sum(axis=0) <= st.occluded_area)
    assert not st.occludes.diagonal().any()
    expected = np.einsum("jhw,ihw->ji", vis.astype(np.int64), occ.astype(np.int64))
    assert np.array_equal(st.overlap, expected)
    assert np.array_equal(st.occludes, (expected > 0) & (st.inter_ratio >= st.inter_threshold))
    assert sum(c for _, _, c in st.on_top_of()) == st.overlap.sum()
    for i in range(n):
        ancestors = st.ancestors(i)
        assert i not in ancestors and len(set(ancestors)) == len(ancestors)
        assert set(st.occluders(i)) <= set(ancestors)
    assert st.top_level() == [i for i in range(n) if not st.occluders(i)]


def test_odd_image_size_is_exact() -> None:
    rng = np.random.default_rng(1)
    vis = rng.random((3, 7, 13)) < 0.5
    occ = (rng.random((3, 7, 13)) < 0.5) & ~vis
    st = occlusion_status(vis, occ)
    expected = np.einsum("jhw,ihw->ji", vis.astype(np.int64), occ.astype(np.int64))
    assert np.array_equal(st.overlap, expected)
    assert np.array_equal(st.visible_area, vis.sum(axis=(1, 2)))


def test_speed_16_instances_vga() -> None:
    rng = np.random.default_rng(0)
    n, h, w = 16, 480, 640
    labels = rng.integers(0, n + 1, size=(h, w))
    vis = np.stack([labels == k + 1 for k in range(n)])
    occ = (rng.random((n, h, w)) < 0.2) & ~vis
    occlusion_status(vis, occ)
    start = time.perf_counter()
    for _ in range(5):
        occlusion_status(vis, occ)
    assert (time.perf_counter() - start) / 5 < 0.05  # a few ms expected; generous for CI


# --- bad input -----------------------------------------------------------------------------


def test_rejects_wrong_ndim() -> None:
    with pytest.raises(InvalidArgumentError, match=r"\(20, 30\)"):
        occlusion_status(np.zeros((H, W), bool), np.zeros((H, W), bool))


def test_rejects_mismatched_shapes() -> None:
    with pytest.raises(InvalidArgumentError, match=r"\(2, 20, 30\) and \(3, 20, 30\)"):
        occlusion_status(np.zeros((2, H, W), bool), np.zeros((3, H, W), bool))


@pytest.mark.parametrize(
    ("value", "dtype", "shown"),
    [(2, np.uint8, "2"), (-1, np.int64, "-1"), (0.5, np.float32, "0.5")],
)
def test_rejects_non_binary_values(value: float, dtype: type, shown: str) -> None:
    vis = np.zeros((1, H, W), dtype)
    vis[0, 3, 4] = value
    with pytest.raises(InvalidArgumentError, match=f"visible.*{shown}"):
        occlusion_status(vis, np.zeros((1, H, W), bool))


def test_rejects_non_numeric_dtype() -> None:
    with pytest.raises(InvalidArgumentError, match="dtype"):
        occlusion_status(np.zeros((1, H, W), dtype=object), np.zeros((1, H, W), bool))


def test_rejects_pixel_both_visible_and_occluded() -> None:
    vis, occ = _masks(3)
    vis[2, 1, 1] = True
    occ[2, 1, 1] = True
    occ[0, 1, 1] = True  # fine: another instance may be hidden there
    with pytest.raises(InvalidArgumentError, match="instance 2"):
        occlusion_status(vis, occ)


@pytest.mark.parametrize("name", ["inter_threshold", "occluded_threshold"])
@pytest.mark.parametrize("value", [-0.1, 1.5, float("nan")])
def test_rejects_thresholds_outside_unit_interval(name: str, value: float) -> None:
    vis, occ = _masks(1)
    with pytest.raises(InvalidArgumentError, match=f"{name}.*{value}"):
        occlusion_status(vis, occ, **{name: value})


def test_rejects_bad_indices_and_depth() -> None:
    st = _two_squares()
    with pytest.raises(InvalidArgumentError, match="index 2"):
        st.occluders(2)
    with pytest.raises(InvalidArgumentError, match="index -1"):
        st.is_occluded(-1)
    with pytest.raises(InvalidArgumentError, match="-1"):
        st.ancestors(1, max_depth=-1)
