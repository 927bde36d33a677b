"""Which OBJECT each policy picks, on hand-made stacks of rectangles (the paper's planner order).

Scenes are drawn by hand: each object is a rectangle (its amodal mask) with a stacking rank and a
flat top at a chosen depth; an object is visible where no higher-ranked rectangle covers it and
occluded elsewhere, so the occlusion graph follows from the drawing (occlusion_status). Depths are
set per object, independently of the stacking, so "highest first" can be told apart from "free
first". The tests check only which instance holds the returned pixel, not the pixel itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from pilepick.core.errors import InvalidArgumentError
from pilepick.perception.base import perceived_from_masks
from pilepick.policies.planner import OcclusionPolicy
from pilepick.policies.registry import make_policy

H, W = 60, 100
FLOOR = 1.0  # m, depth of the bin floor
TARGET = 7


@dataclass(frozen=True)
class Box:
    """An object: class, rectangle rows [r0, r1) x cols [c0, c1), stacking rank, depth of its top (m)."""

    name: str
    class_id: int
    r0: int
    r1: int
    c0: int
    c1: int
    rank: int
    depth: float

    def amodal(self) -> np.ndarray:
        mask = np.zeros((H, W), bool)
        mask[self.r0:self.r1, self.c0:self.c1] = True
        return mask


def render(boxes: list[Box]) -> tuple[dict, object, list[str]]:
    """(observation, perceived, names) of a stack of boxes."""
    amodal = np.array([b.amodal() for b in boxes]).reshape(len(boxes), H, W)
    visible = np.zeros_like(amodal)
    depth = np.full((H, W), FLOOR, np.float32)
    for k, b in enumerate(boxes):
        above = np.zeros((H, W), bool)
        for other in boxes:
            if other.rank > b.rank:
                above |= other.amodal()
        visible[k] = amodal[k] & ~above
        depth[visible[k]] = b.depth
    occluded = amodal & ~visible
    perceived = perceived_from_masks(np.array([b.class_id for b in boxes]), np.ones(len(boxes)),
                                     visible, occluded)
    obs = {"rgb": np.zeros((H, W, 3), np.uint8), "depth": depth, "target": np.int64(TARGET),
           "bin_mask": np.ones((H, W), np.int8)}
    return obs, perceived, [b.name for b in boxes]


def picked(policy_name: str, boxes: list[Box], policy=None) -> str:
    """The name of the box whose visible mask holds the policy's pick pixel."""
    obs, perceived, names = render(boxes)
    policy = policy or make_policy(policy_name)
    row, col = policy.act(obs, perceived)
    holders = [names[k] for k, inst in enumerate(perceived.instances) if inst.visible[row, col]]
    assert len(holders) == 1, (row, col, holders)
    return holders[0]


def chain(depths: dict[str, float]) -> list[Box]:
    """Target T under A, A under B, B under C, C under D (each covers the right part of the one
    below): T <- A <- B <- C <- D, 4 levels. Each object's own part stays visible."""
    spec = [("T", TARGET, 0, 30), ("A", 1, 15, 45), ("B", 2, 30, 60), ("C", 3, 45, 75), ("D", 4, 60, 90)]
    return [Box(n, c, 10, 50, c0, c1, rank, depths[n]) for rank, (n, c, c0, c1) in enumerate(spec)]


def test_the_chain_scene_has_the_drawn_occlusion_graph():
    _, perceived, _ = render(chain(dict(T=0.9, A=0.9, B=0.9, C=0.9, D=0.9)))
    status = perceived.status
    assert [status.occluders(k) for k in range(5)] == [[1], [2], [3], [4], []]
    assert status.ancestors(0, max_depth=3) == [1, 2, 3]


def test_the_search_stops_at_three_levels_and_takes_the_highest_ancestor_when_none_is_free():
    """D, the only free object, is four levels up: out of reach; of T's 3-level ancestors (all
    occluded), the highest, C, comes first (depth 1 or 2 would give A or B)."""
    boxes = chain(dict(T=0.80, A=0.90, B=0.88, C=0.86, D=0.70))
    assert picked("occlusion", boxes) == "C"
    assert picked("occlusion", boxes, OcclusionPolicy(max_depth=1)) == "A"
    assert picked("occlusion", boxes, OcclusionPolicy(max_depth=2)) == "B"
    assert picked("occlusion", boxes, OcclusionPolicy(max_depth=4)) == "D"


def test_an_unoccluded_ancestor_comes_before_higher_occluded_ones():
    """Three levels, C free: C is picked although A and B stand higher."""
    boxes = chain(dict(T=0.80, A=0.70, B=0.72, C=0.90, D=0.0))[:4]
    assert picked("occlusion", boxes) == "C"


def test_of_several_free_ancestors_the_highest_is_picked_first():
    """T is covered by A (left) and B (right), both free; E lies apart and stands highest."""
    def scene(depth_a: float, depth_b: float) -> list[Box]:
        return [Box("T", TARGET, 10, 40, 20, 50, 0, 0.95),
                Box("A", 1, 5, 45, 5, 28, 1, depth_a),
                Box("B", 2, 5, 45, 42, 65, 1, depth_b),
                Box("E", 3, 10, 40, 75, 95, 0, 0.5)]
    assert picked("occlusion", scene(0.85, 0.90)) == "A"
    assert picked("occlusion", scene(0.90, 0.85)) == "B"


def test_a_free_target_is_picked_even_when_others_stand_higher():
    boxes = [Box("T", TARGET, 10, 40, 10, 40, 0, 0.95), Box("E", 3, 10, 40, 60, 90, 0, 0.6)]
    assert picked("occlusion", boxes) == "T"
    assert picked("height", boxes) == "E"


def test_greedy_picks_the_visible_target_the_planner_its_obstacle():
    boxes = chain(dict(T=0.80, A=0.90, B=0.88, C=0.86, D=0.70))[:2]  # T under A
    assert picked("greedy", boxes) == "T"
    assert picked("occlusion", boxes) == "A"


def test_a_target_not_perceived_makes_the_planner_dig_the_largest_and_greedy_the_highest():
    boxes = [Box("X", 1, 5, 45, 5, 45, 0, 0.9), Box("Y", 2, 10, 40, 60, 90, 0, 0.8)]  # X larger, Y higher
    assert picked("occlusion", boxes) == "X"
    assert picked("occlusion", boxes, OcclusionPolicy(dig="highest")) == "Y"
    assert picked("greedy", boxes) == "Y"


def test_the_largest_dig_rule_takes_the_largest_unoccluded_object():
    """No target seen. X (small, highest), Y (large, lower), Z (largest of all, but under W):
    highest digs X; largest digs Y, the largest object nothing covers."""
    boxes = [Box("X", 1, 5, 15, 5, 15, 0, 0.80), Box("Y", 2, 5, 45, 25, 55, 0, 0.90),
             Box("Z", 3, 5, 55, 60, 98, 0, 0.95), Box("W", 4, 20, 40, 70, 90, 1, 0.85)]
    _, perceived, _ = render(boxes)
    assert perceived.status.occluders(2) == [3]
    assert picked("occlusion", boxes) == "Y"  # the default
    assert picked("occlusion", boxes, OcclusionPolicy(dig="largest")) == "Y"
    assert picked("occlusion", boxes, make_policy("occlusion:dig=highest")) == "X"
    assert picked("greedy", boxes) == "X"  # the baselines keep digging the highest


def test_the_largest_dig_rule_falls_back_to_occluded_objects_and_leaves_a_seen_target_alone():
    from pilepick.policies.choices import largest_free
    # A (large) lies under B's corner; C (medium) apart; B small on top
    boxes = [Box("A", 1, 5, 55, 5, 50, 0, 0.9), Box("B", 2, 5, 30, 35, 60, 1, 0.8),
             Box("C", 3, 10, 40, 65, 95, 0, 0.9)]
    _, perceived, _ = render(boxes)
    assert perceived.status.occluders(0) == [1]
    assert largest_free(perceived) == 2                 # of the free B and C, the larger
    assert largest_free(perceived, among=[0]) == 0      # only occluded ones asked for: the largest of them
    assert largest_free(perceived, among=[]) is None
    # a seen target under A is still dug out through A, whatever the rule
    chained = chain(dict(T=0.80, A=0.90, B=0.88, C=0.86, D=0.70))[:2]
    assert picked("occlusion", chained, OcclusionPolicy(dig="largest")) == "A"
    with pytest.raises(InvalidArgumentError, match="dig must be one of"):
        OcclusionPolicy(dig="deepest")


def test_a_fully_buried_target_is_dug_out_through_its_occluder():
    """The oracle reports a target with no visible pixel: its occluder is picked, not the highest."""
    boxes = [Box("T", TARGET, 20, 30, 20, 30, 0, 0.95), Box("A", 1, 10, 40, 10, 40, 1, 0.9),
             Box("E", 3, 10, 40, 60, 90, 0, 0.6)]
    assert picked("occlusion", boxes) == "A"
    assert picked("greedy", boxes) == "E"  # greedy sees no target: the highest


def test_the_planner_removes_the_obstacles_top_down_then_takes_the_target():
    """T <- A <- B, with a higher unrelated E: one policy through the episode picks B, A, T
    (each pick removes the object); height order would take E first."""
    boxes = chain(dict(T=0.80, A=0.86, B=0.88, C=0.0, D=0.0))[:3] + [Box("E", 9, 52, 60, 0, 100, 0, 0.6)]
    policy = make_policy("occlusion")
    policy.reset(0)
    order = []
    for _ in range(3):
        name = picked("occlusion", boxes, policy)
        order.append(name)
        boxes = [b for b in boxes if b.name != name]
    assert order == ["B", "A", "T"]
    assert picked("height", chain(dict(T=0.80, A=0.86, B=0.88, C=0.0, D=0.0))[:3]
                  + [Box("E", 9, 52, 60, 0, 100, 0, 0.6)]) == "E"


def test_max_depth_below_one_is_refused():
    with pytest.raises(InvalidArgumentError, match="max_depth 0"):
        OcclusionPolicy(max_depth=0)


def test_a_target_hidden_by_nothing_perceived_makes_the_planner_dig():
    """The oracle reports a target with no visible pixel and no occluder (e.g. hidden under
    something perception missed): no ancestor to pick, so it digs (dig=highest: the highest object)."""
    obs, perceived, names = render([Box("X", 1, 10, 40, 10, 40, 0, 0.9), Box("Y", 2, 10, 40, 60, 90, 0, 0.8)])
    hidden = perceived_from_masks(np.array([1, 2, TARGET]), np.ones(3),
                                  np.array([i.visible for i in perceived.instances] + [np.zeros((H, W), bool)]),
                                  np.array([i.occluded for i in perceived.instances] + [Box(
                                      "T", TARGET, 45, 55, 10, 20, 0, 1.0).amodal()]))
    row, col = make_policy("occlusion:dig=highest").act(obs, hidden)
    assert hidden.instances[1].visible[row, col]  # Y, the highest


def test_the_random_policy_picks_visible_objects_only_and_repeats_with_its_seed():
    boxes = [Box("P", 1, 5, 20, 5, 20, 0, 0.9), Box("Q", 2, 5, 20, 40, 55, 0, 0.9),
             Box("R", 3, 35, 50, 5, 20, 0, 0.9), Box("S", 4, 35, 50, 40, 55, 1, 0.9),
             Box("G", 5, 35, 50, 40, 55, 0, 0.9)]  # G lies wholly under S: never picked
    def sequence(policy, n=24):
        return [picked("random", boxes, policy) for _ in range(n)]
    fresh = sequence(make_policy("random"))
    assert set(fresh) == {"P", "Q", "R", "S"}
    seeded = make_policy("random")
    seeded.reset(0)
    assert sequence(seeded) == fresh  # a new policy is seeded 0
    seeded.reset(5)
    assert sequence(seeded) != fresh


def test_objects_set_aside_stay_explained_when_the_unexplained_region_is_dug():
    """A and C (perceived) each fail twice; B, seen in depth only, is dug next, not A though
    A stands higher: every perceived mask explains its pixels."""
    depth = np.full((H, W), FLOOR, np.float32)
    a, c, b = (Box("A", 1, 5, 25, 5, 30, 0, 0.85).amodal(), Box("C", 2, 5, 25, 60, 90, 0, 0.9).amodal(),
               Box("B", 3, 35, 55, 30, 60, 0, 0.95).amodal())
    depth[a], depth[c], depth[b] = 0.85, 0.9, 0.95
    obs = {"rgb": np.zeros((H, W, 3), np.uint8), "depth": depth, "target": np.int64(TARGET),
           "bin_mask": np.ones((H, W), np.int8)}
    perceived = perceived_from_masks(np.array([1, 2]), np.ones(2), np.array([a, c]), np.zeros((2, H, W), bool))
    policy = make_policy("height")
    policy.reset(0)
    where = []
    for _ in range(5):
        row, col = policy.act(obs, perceived)  # nothing ever moves
        where.append("A" if a[row, col] else "C" if c[row, col] else "B" if b[row, col] else "?")
    assert where == ["A", "A", "C", "C", "B"]


def test_a_retried_object_is_picked_away_from_earlier_pixels_and_a_small_one_still_inside():
    obs, perceived, _ = render([Box("A", 1, 5, 45, 5, 65, 0, 0.9)])
    policy = make_policy("height")
    policy.reset(0)
    pixels = [tuple(policy.act(obs, perceived)) for _ in range(2)]  # the second retries A
    assert np.hypot(pixels[1][0] - pixels[0][0], pixels[1][1] - pixels[0][1]) > policy.retry_radius
    obs, perceived, _ = render([Box("a", 1, 20, 23, 20, 23, 0, 0.9)])  # 3 x 3: inside one disk
    policy.reset(0)
    for _ in range(2):
        row, col = policy.act(obs, perceived)
        assert perceived.instances[0].visible[row, col]


def test_pixel_sizes_keep_their_size_in_the_bin_at_another_resolution():
    """The same small square on the same camera at 320 x 240 and at 640 x 480: the first pick is
    the same spot (the pixel doubled), and the retry keeps the retry radius scaled to the image (6
    pixels at 320 wide, 12 at 640), so it lands twice as far away (with 6 pixels at 640 wide, 11.3
    pixels away): core.image_size.at_width."""
    steps = {}
    for k in (1, 2):
        h, w = 240 * k, 320 * k
        square = np.zeros((h, w), bool)
        square[100 * k:114 * k, 150 * k:164 * k] = True  # small: the retry lands just past the radius
        depth = np.where(square, 0.9, FLOOR).astype(np.float32)
        obs = {"rgb": np.zeros((h, w, 3), np.uint8), "depth": depth, "target": np.int64(TARGET),
               "bin_mask": np.ones((h, w), np.int8)}
        perceived = perceived_from_masks(np.array([1]), np.ones(1), square[None], np.zeros((1, h, w), bool))
        policy = make_policy("height")
        policy.reset(0)
        first, second = (np.array(policy.act(obs, perceived), float) for _ in range(2))
        steps[k] = (first, float(np.hypot(*(second - first))))
    assert np.abs(steps[2][0] - 2 * steps[1][0]).max() <= 2
    assert 6 < steps[1][1] < 8 and abs(steps[2][1] - 2 * steps[1][1]) < 1


def test_unexplained_regions_need_the_same_area_in_the_bin_at_any_resolution():
    policy = make_policy("greedy")
    nothing = perceived_from_masks(np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 480, 640), bool),
                                   np.zeros((0, 480, 640), bool))
    for side, picked in ((15, False), (20, True)):  # 225 and 400 pixels at 640 wide; 80 at 320 is 320 at 640
        depth = np.full((480, 640), FLOOR, np.float32)
        depth[100:100 + side, 200:200 + side] = 0.9
        obs = {"rgb": np.zeros((480, 640, 3), np.uint8), "depth": depth, "target": np.int64(TARGET),
               "bin_mask": np.ones((480, 640), np.int8)}
        policy.reset(0)
        row, col = policy.act(obs, nothing)
        assert (depth[row, col] < FLOOR) == picked, side
