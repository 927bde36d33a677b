"""Invariants of pilepick.sim.occlusion.occlusion_status on random masks (hypothesis).

Masks are drawn as random stacks: each instance is a random rectangle with a random stacking
rank, visible where no higher-ranked rectangle covers it (so visible masks are pairwise
disjoint, as in a rendered image) and occluded elsewhere; a random extra hidden part (as under
the bin's rim) is added to some.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pilepick.sim.occlusion import occlusion_status

H, W = 12, 16

rect = st.tuples(st.integers(0, H - 1), st.integers(1, H), st.integers(0, W - 1), st.integers(1, W))


@st.composite
def stacks(draw) -> tuple[np.ndarray, np.ndarray]:
    n = draw(st.integers(0, 6))
    amodal = np.zeros((n, H, W), bool)
    for k in range(n):
        r0, dr, c0, dc = draw(rect)
        amodal[k, r0:r0 + dr, c0:c0 + dc] = True
    ranks = draw(st.permutations(list(range(n))))
    visible = np.zeros_like(amodal)
    for k in range(n):
        above = amodal[[j for j in range(n) if ranks[j] > ranks[k]]].any(axis=0)
        visible[k] = amodal[k] & ~above
        if draw(st.booleans()):  # a part hidden by nothing perceived
            visible[k, : draw(st.integers(0, H)), :] = False
    return visible, amodal & ~visible


@settings(max_examples=60, deadline=None, database=None)
@given(stacks(), st.floats(0, 1), st.floats(0, 1))
def test_status_invariants(masks, inter_threshold, occluded_threshold):
    visible, occluded = masks
    n = len(visible)
    s = occlusion_status(visible, occluded, inter_threshold=inter_threshold,
                         occluded_threshold=occluded_threshold)
    assert s.num_instances == n
    amodal = visible | occluded
    assert not (visible & occluded).any()  # disjoint per instance (the generator's promise)
    np.testing.assert_array_equal(s.visible_area, visible.reshape(n, H * W).sum(1))
    np.testing.assert_array_equal(s.occluded_area, occluded.reshape(n, H * W).sum(1))
    np.testing.assert_array_equal(s.amodal_area, amodal.reshape(n, H * W).sum(1))
    assert np.all((0 <= s.occlusion_ratio) & (s.occlusion_ratio <= 1))
    assert np.all((0 <= s.inter_ratio) & (s.inter_ratio <= 1))
    for i in range(n):
        expected = s.occluded_area[i] / s.amodal_area[i] if s.amodal_area[i] else 0.0
        assert s.occlusion_ratio[i] == expected
        assert s.is_occluded(i) == bool(s.occluded_area[i] > 0 and expected >= occluded_threshold)
        assert sum(s.inter_ratio[:, i]) <= 1 + 1e-12  # visible masks are disjoint
        for j in range(n):
            overlap = int(np.count_nonzero(visible[j] & occluded[i])) if i != j else 0
            assert s.overlap[j, i] == overlap
            ratio = overlap / s.amodal_area[i] if s.amodal_area[i] else 0.0
            assert s.inter_ratio[j, i] == ratio
            # every edge is backed by an overlap, and every large enough overlap is an edge
            assert s.occludes[j, i] == (i != j and overlap > 0 and ratio >= inter_threshold)
        occluders = s.occluders(i)
        assert sorted(occluders) == [j for j in range(n) if s.occludes[j, i]]
        assert [s.inter_ratio[j, i] for j in occluders] == sorted((s.inter_ratio[j, i] for j in occluders),
                                                                  reverse=True)
        ancestors = s.ancestors(i)
        assert i not in ancestors and len(set(ancestors)) == len(ancestors)
        assert ancestors[:len(occluders)] == occluders
        assert set(s.ancestors(i, max_depth=1)) == set(occluders)
        assert set(s.ancestors(i, max_depth=2)) <= set(ancestors)
        # closure: every occluder of an ancestor is an ancestor (or i itself)
        for a in ancestors:
            assert set(s.occluders(a)) <= set(ancestors) | {i}
    assert s.top_level() == [i for i in range(n) if not s.occludes[:, i].any()]
    assert sorted((j, i) for j, i, _ in s.on_top_of()) == sorted(zip(*np.nonzero(s.overlap)))



def test_to_dict_names_every_field_with_its_values():
    visible = np.zeros((2, H, W), bool)
    visible[0, :4, :4] = visible[1, 4:8, :4] = True
    occluded = np.zeros_like(visible)
    occluded[1, :4, :4] = True  # 1 lies under 0
    s = occlusion_status(visible, occluded)
    d = s.to_dict()
    assert d == {"visible_area": [16, 16], "occluded_area": [0, 16], "amodal_area": [16, 32],
                 "occlusion_ratio": [0.0, 0.5], "overlap": [[0, 16], [0, 0]],
                 "inter_ratio": [[0.0, 0.5], [0.0, 0.0]], "occludes": [[False, True], [False, False]],
                 "inter_threshold": 0.1, "occluded_threshold": 0.3}


def test_bad_input_is_named_in_the_error():
    import pytest

    from pilepick.core.errors import InvalidArgumentError
    ok = np.zeros((1, H, W), bool)
    for kwargs, words in (({"inter_threshold": 2.0}, "inter_threshold"),
                          ({"occluded_threshold": -1.0}, "occluded_threshold")):
        with pytest.raises(InvalidArgumentError, match=words):
            occlusion_status(ok, ok, **kwargs)
    with pytest.raises(InvalidArgumentError, match="visible"):
        occlusion_status(np.full((1, H, W), 2), ok)
    with pytest.raises(InvalidArgumentError, match="occluded"):
        occlusion_status(ok, np.full((1, H, W), 2))
    with pytest.raises(InvalidArgumentError, match="occluded"):
        occlusion_status(ok, np.zeros((H, W), bool))
    both = np.ones((1, H, W), bool)
    with pytest.raises(InvalidArgumentError, match="expected disjoint visible and occluded"):
        occlusion_status(both, both)
    s = occlusion_status(ok, ok)
    for bad in (0.5, "0", True):
        with pytest.raises(InvalidArgumentError, match=f"must be an int, got {bad!r}"):
            s.occluders(bad)
    for bad in (1.5, True):
        with pytest.raises(InvalidArgumentError, match=f"max_depth must be an int or None, got {bad!r}"):
            s.ancestors(0, max_depth=bad)
