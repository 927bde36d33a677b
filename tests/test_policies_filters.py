"""Tests for pilepick.policies.filters and the planner's options (authors' filters, target gate)."""

from __future__ import annotations

import numpy as np
import pytest

from pilepick.core.errors import InvalidArgumentError
from pilepick.perception.base import perceived_from_masks
from pilepick.policies.filters import authors_filter
from pilepick.policies.planner import OcclusionPolicy
from pilepick.policies.registry import make_policy

H, W = 30, 40


def _rect(r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
    m = np.zeros((H, W), bool)
    m[r0:r1, c0:c1] = True
    return m


def _perceived(items):  # [(class_id, score, visible, occluded)]
    ids, scores, vis, occ = zip(*items)
    return perceived_from_masks(np.array(ids), np.array(scores, float), np.array(vis), np.array(occ))


def test_low_visible_ratio_is_dropped_but_never_the_target():
    sliver = _rect(0, 2, 0, 10)               # 20 visible px of 200: ratio 0.1, dropped (<= 0.1)
    hidden = _rect(2, 20, 0, 10) & ~sliver
    perceived = _perceived([(1, 0.9, _rect(20, 30, 0, 10), np.zeros((H, W), bool)),
                            (2, 0.8, sliver, hidden),
                            (3, 0.7, sliver.copy(), hidden.copy())])
    assert authors_filter(perceived, target_class=1) == [0]
    assert authors_filter(perceived, target_class=3) == [0, 2]   # the target's class is kept


def test_of_two_duplicates_the_target_then_the_higher_score_is_kept():
    a, b = _rect(0, 10, 0, 10), _rect(0, 10, 1, 11)   # IoU 90/110 = 0.82
    empty = np.zeros((H, W), bool)
    perceived = _perceived([(2, 0.9, a, empty), (1, 0.6, b, empty), (3, 0.5, _rect(20, 30, 20, 30), empty)])
    assert authors_filter(perceived, target_class=1) == [1, 2]   # the target's class wins
    assert authors_filter(perceived, target_class=3) == [0, 2]   # else the higher score
    far = _rect(0, 10, 5, 15)                                    # IoU 50/150: not a duplicate
    assert authors_filter(_perceived([(2, 0.9, a, empty), (3, 0.8, far, empty)]), 1) == [0, 1]


def test_target_gate_picks_a_slightly_occluded_target_directly():
    # the target (class 1) is 15 % occluded by an obstacle (class 2) lying over its corner
    target_amodal = _rect(5, 25, 5, 25)                            # 400 px
    obstacle = _rect(0, 10, 0, 17)
    target_visible = target_amodal & ~obstacle                     # 60 px hidden: ratio 0.15
    perceived = _perceived([(2, 0.9, obstacle, np.zeros((H, W), bool)),
                            (1, 0.9, target_visible, target_amodal & obstacle)])
    depth = np.full((H, W), 1.0, np.float32)
    depth[obstacle] = 0.9
    obs = {"target": 1, "depth": depth[..., None]}
    assert OcclusionPolicy().choose(obs, perceived) == 0                   # an occluder: clear it
    assert OcclusionPolicy(target_gate=0.1).choose(obs, perceived) == 0    # 0.15 >= 0.1: occluded
    assert OcclusionPolicy(target_gate=0.3).choose(obs, perceived) == 1    # 0.15 < 0.3: the target


def test_occluded_share_finds_the_occluder_of_a_target_whose_edge_is_too_weak():
    """A predicted occluded mask of 5 % of the target, under an obstacle: below the graph's
    0.1 inter-instance ratio, so no edge; occluded_share 0.04 takes the obstacle, 0.06 does not."""
    target_amodal = _rect(5, 25, 5, 25)                            # 400 px
    obstacle = _rect(0, 7, 13, 30)                                 # covers rows 5-6, cols 13-24 of it
    hidden = target_amodal & obstacle                              # 24 px: ratio 0.06
    hidden[6, 13:17] = False                                       # 20 px: ratio 0.05
    perceived = _perceived([(2, 0.9, obstacle, np.zeros((H, W), bool)),
                            (1, 0.9, target_amodal & ~obstacle, hidden),
                            (3, 0.8, _rect(26, 30, 0, 40), np.zeros((H, W), bool))])
    assert perceived.status.occluders(1) == [] and perceived.status.overlap[0, 1] == 20
    depth = np.full((H, W), 1.0, np.float32)
    depth[obstacle] = 0.9
    obs = {"target": 1, "depth": depth[..., None]}
    assert OcclusionPolicy(occluded_share=None).choose(obs, perceived) == 1       # off: the target
    assert OcclusionPolicy().choose(obs, perceived) == 0                          # default 0.04: the obstacle
    assert OcclusionPolicy(occluded_share=0.04).choose(obs, perceived) == 0       # 0.05 >= 0.04
    assert OcclusionPolicy(occluded_share=0.06).choose(obs, perceived) == 1
    assert OcclusionPolicy(occluded_share=0.04).covering(perceived, 1) == [0]
    assert make_policy("occlusion:occluded_share=0.06").occluded_share == 0.06
    assert make_policy("occlusion:occluded_share=none").occluded_share is None
    # exact masks (an oracle's) are read as they are: a cover below the graph's threshold is no obstacle
    exact = perceived_from_masks(np.array([2, 1, 3]), np.ones(3), np.array([i.visible for i in perceived.instances]),
                                 np.array([i.occluded for i in perceived.instances]), exact=True)
    assert exact.subset([0, 1]).exact and not perceived.subset([0, 1]).exact
    assert OcclusionPolicy().covering(exact, 1) == [] and OcclusionPolicy().choose(obs, exact) == 1
    # nothing seen over the occluded part: nothing to clear, the target is picked
    alone = _perceived([(1, 0.9, target_amodal & ~obstacle, hidden),
                        (3, 0.8, _rect(26, 30, 0, 40), np.zeros((H, W), bool))])
    assert OcclusionPolicy(occluded_share=0.04).choose(obs, alone) == 0
    with pytest.raises(InvalidArgumentError, match="occluded_share"):
        OcclusionPolicy(occluded_share=1.5)


def test_doubt_clears_the_higher_neighbour_of_a_low_scoring_target():
    """A target detected with a low score and no predicted occluded mask, beside an obstacle that
    stands 3 cm higher along their border (and a lower neighbour on its other side, and a higher
    object that does not touch it): doubt takes the higher neighbour for its obstacle."""
    empty = np.zeros((H, W), bool)
    target, higher, lower, far = _rect(10, 20, 10, 20), _rect(10, 20, 0, 10), _rect(10, 20, 20, 28), _rect(0, 4, 34, 40)
    depth = np.full((H, W), 1.0, np.float32)
    depth[target], depth[higher], depth[lower], depth[far] = 0.95, 0.92, 0.97, 0.80
    obs = {"target": 1, "depth": depth[..., None]}

    def perceived(score: float, exact: bool = False):
        return perceived_from_masks(np.array([2, 1, 3, 4]), np.array([0.9, score, 0.9, 0.9]),
                                    np.array([higher, target, lower, far]), np.array([empty] * 4), exact=exact)

    doubtful = perceived(0.5)
    assert doubtful.status.occluders(1) == []
    assert OcclusionPolicy(doubt=None).choose(obs, doubtful) == 1           # off: the target
    assert OcclusionPolicy().choose(obs, doubtful) == 0                     # the default 0.7
    assert OcclusionPolicy(doubt=0.7).choose(obs, doubtful) == 0            # 0.5 < 0.7: the higher neighbour
    assert OcclusionPolicy(doubt=0.7).doubted(doubtful, 1, depth) == [0]
    assert OcclusionPolicy(doubt=0.4).choose(obs, doubtful) == 1            # 0.5 >= 0.4: the target
    assert OcclusionPolicy(doubt=0.7).choose(obs, perceived(0.9)) == 1      # a confident target
    assert OcclusionPolicy(doubt=0.7).choose(obs, perceived(0.5, exact=True)) == 1  # exact masks as they are
    no_higher = depth.copy()
    no_higher[higher] = 0.96                                                # the neighbour now lies lower
    assert OcclusionPolicy(doubt=0.7).choose({"target": 1, "depth": no_higher[..., None]}, doubtful) == 1
    assert make_policy("occlusion:doubt=0.7").doubt == 0.7
    assert make_policy("occlusion:doubt=none").doubt is None
    with pytest.raises(InvalidArgumentError, match="doubt"):
        OcclusionPolicy(doubt=1.5)


def test_the_auto_surface_picks_a_spilled_predicted_mask_on_the_object_and_exact_masks_at_their_top():
    # the target's mask spills 6 columns onto a neighbour standing 5 cm higher
    empty = np.zeros((H, W), bool)
    target, neighbour = _rect(5, 25, 2, 22), _rect(5, 25, 22, 34)
    spilled = target | _rect(5, 25, 22, 28)
    depth = np.full((H, W), 1.0, np.float32)
    depth[target], depth[neighbour] = 0.95, 0.90
    obs = {"target": 1, "depth": depth[..., None]}
    masks = (np.array([1]), np.ones(1), np.array([spilled]), np.array([empty]))
    predicted, exact = perceived_from_masks(*masks), perceived_from_masks(*masks, exact=True)
    policy = make_policy("greedy")
    assert policy.surface == "auto" and policy.surface_for(predicted) == "piece" and policy.surface_for(exact) == "top"
    row, col = policy.act(obs, predicted)
    assert target[row, col]                                     # on the object itself
    policy.reset(0)
    row, col = policy.act(obs, exact)
    assert neighbour[row, col]                                  # the whole mask's top (an exact mask never spills)
    assert make_policy("greedy:surface=piece").surface_for(exact) == "piece"
    with pytest.raises(InvalidArgumentError, match="surface"):
        make_policy("greedy:surface=highest")
