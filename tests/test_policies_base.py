"""Tests for what every policy does when perception is imperfect (pilepick.policies.base.Policy.act)."""

from __future__ import annotations

import numpy as np

from pilepick.perception.base import perceived_from_masks
from pilepick.policies.registry import make_policy

H, W = 40, 60


def scene() -> dict:
    """Bin floor at 1.0 m; box A (rows 5-15, cols 5-20) at 0.9 m; box B (rows 25-35, cols 30-50)
    at 0.95 m; a wall outside the bin mask at 0.8 m. Target class 7."""
    depth = np.full((H, W), 1.0, np.float32)
    depth[5:15, 5:20] = 0.9
    depth[25:35, 30:50] = 0.95
    depth[:, 55:] = 0.8
    bin_mask = np.zeros((H, W), np.int8)
    bin_mask[:, :55] = 1
    return {"rgb": np.zeros((H, W, 3), np.uint8), "depth": depth, "target": np.int64(7), "bin_mask": bin_mask}


def box(rows: slice, cols: slice) -> np.ndarray:
    mask = np.zeros((H, W), bool)
    mask[rows, cols] = True
    return mask


A, B = box(slice(5, 15), slice(5, 20)), box(slice(25, 35), slice(30, 50))


def perceived(*masks: np.ndarray, classes: tuple[int, ...] | None = None):
    n = len(masks)
    return perceived_from_masks(np.array(classes or (1,) * n), np.ones(n), np.array(masks, bool).reshape(n, H, W),
                                np.zeros((n, H, W), bool))


def test_nothing_perceived_picks_the_highest_unexplained_thing_in_the_bin():
    obs = scene()
    for name in ("greedy", "height", "occlusion", "random"):
        policy = make_policy(name)
        policy.reset(0)
        row, col = policy.act(obs, perceived())
        assert A[row, col], name  # A stands higher than B; the wall is outside the bin
    row, col = make_policy("height").act(obs, perceived(A))
    assert A[row, col]  # a perceived object comes first
    row, col = make_policy("greedy").act(obs, perceived(B))  # target not seen: dig the highest seen
    assert B[row, col]


def test_without_a_bin_mask_nothing_perceived_picks_the_image_centre():
    obs = scene()
    del obs["bin_mask"]
    assert make_policy("greedy").act(obs, perceived()).tolist() == [H // 2, W // 2]


def test_an_object_picked_at_twice_and_still_there_is_set_aside_then_retried():
    obs = scene()
    policy = make_policy("height")
    policy.reset(0)
    both = perceived(A, B)
    first, second = policy.act(obs, both), policy.act(obs, both)
    assert A[tuple(first)] and A[tuple(second)] and tuple(first) != tuple(second)
    row, col = policy.act(obs, both)  # A is still there after two picks: try B
    assert B[row, col]
    obs["depth"][B] = 1.0  # B was picked
    row, col = policy.act(obs, perceived(A))  # nothing else left, nothing unexplained: A again
    assert A[row, col]


def test_the_target_is_picked_when_seen_even_below_others():
    obs = scene()
    policy = make_policy("greedy")
    row, col = policy.act(obs, perceived(A, B, classes=(1, 7)))
    assert B[row, col]


def test_a_pick_that_moved_something_is_not_a_failure():
    """The pixel of a successful pick lands on the object below: that object is not set aside."""
    obs = scene()
    policy = make_policy("height")
    policy.reset(0)
    under = A | B
    assert A[tuple(policy.act(obs, perceived(A, B)))]
    obs["depth"][A] = 0.95  # A was lifted: B (now larger) is seen where A was
    assert under[tuple(policy.act(obs, perceived(under)))]
    assert len(policy.failed) == 0
    again = policy.act(obs, perceived(under))  # that pick failed (nothing changed): one failure only
    assert len(policy.failed) == 1 and under[tuple(again)]


def test_the_target_is_not_set_aside_but_retried_elsewhere_on_it():
    obs = scene()
    policy = make_policy("greedy")
    policy.reset(0)
    both = perceived(A, B, classes=(7, 1))
    pixels = [tuple(policy.act(obs, both)) for _ in range(3)]
    assert all(A[p] for p in pixels) and len(set(pixels)) == 3 and len(policy.failed) == 2
