"""Scoring on hand-built occlusion graphs (masks drawn by hand, status from occlusion_status)."""

from __future__ import annotations

import numpy as np
import pytest

from pilepick.env.scoring import EpisodeScores, judge_pick
from pilepick.sim.occlusion import occlusion_status


def _chain_status():
    """Three objects: 0 (target) under 1, 1 under 2; 3 lies apart."""
    h, w = 20, 40
    amodal = np.zeros((4, h, w), bool)
    amodal[0, 5:15, 0:12] = True
    amodal[1, 5:15, 8:20] = True
    amodal[2, 5:15, 16:28] = True
    amodal[3, 5:15, 32:38] = True
    visible = amodal.copy()
    visible[0, :, 8:12] = False  # 1 covers 0
    visible[1, :, 16:20] = False  # 2 covers 1
    return occlusion_status(visible, amodal & ~visible)


def test_judging_against_a_chain():
    status = _chain_status()
    assert status.ancestors(0) == [1, 2]
    first = judge_pick(status, target=0, lifted=2, aimed_at=2)
    assert first.required and not first.unnecessary and not first.breaks_order and first.target_occluded
    stray = judge_pick(status, target=0, lifted=3, aimed_at=3)
    assert stray.unnecessary and stray.breaks_order
    premature = judge_pick(status, target=0, lifted=0, aimed_at=0)
    assert premature.attempted_target and premature.breaks_order
    failed = judge_pick(status, target=0, lifted=None, aimed_at=0)
    assert failed.failed and failed.attempted_target and failed.breaks_order
    missed_obstacle = judge_pick(status, target=0, lifted=None, aimed_at=2)
    assert missed_obstacle.failed and not missed_obstacle.attempted_target and missed_obstacle.breaks_order


def test_a_free_target_may_be_picked_at_once():
    status = _chain_status()
    judgement = judge_pick(status, target=3, lifted=3, aimed_at=3)
    assert judgement.lifted_target and not judgement.target_occluded and not judgement.breaks_order


def test_episode_scores_accumulate():
    status = _chain_status()
    scores = EpisodeScores()
    scores.add(judge_pick(status, 0, 2, 2), collateral=0, sim_time=1.0, target_in_box=False)
    assert scores.num_picks == 1 and not scores.success and not scores.order_correct
    scores.add(judge_pick(status, 0, 3, 3), collateral=1, sim_time=1.0, target_in_box=False)
    scores.add(judge_pick(status, 0, 0, 0), collateral=0, sim_time=1.0, target_in_box=True)
    assert scores.success and not scores.order_correct
    assert scores.unnecessary_picks == 1 and scores.premature_target_picks == 1 and scores.collateral == 1
    assert scores.sim_time == 3.0


def test_a_correct_order():
    status = _chain_status()
    after_two = occlusion_status(np.zeros((1, 20, 40), bool), np.zeros((1, 20, 40), bool))
    scores = EpisodeScores()
    scores.add(judge_pick(status, 0, 2, 2), 0, 1.0, False)
    scores.add(judge_pick(status, 0, 1, 1), 0, 1.0, False)
    scores.add(judge_pick(after_two, 0, 0, 0), 0, 1.0, True)
    assert scores.success and scores.order_correct and scores.unnecessary_picks == 0


def _status(visible: np.ndarray, amodal: np.ndarray):
    return occlusion_status(visible, amodal & ~visible)


def _free_target_status():
    """The chain after 1 and 2 are gone: the target 0 is free, 3 lies apart."""
    h, w = 20, 40
    amodal = np.zeros((2, h, w), bool)
    amodal[0, 5:15, 0:12] = True
    amodal[1, 5:15, 32:38] = True
    return _status(amodal.copy(), amodal)


def test_every_counter_on_a_scripted_episode():
    """Six picks with hand-derived counts: required, failed at the occluded target, unnecessary
    with collateral, required, failed at the free target, the target."""
    chain, free = _chain_status(), _free_target_status()
    scores = EpisodeScores()
    script = [(chain, 2, 2, 0), (chain, None, 0, 0), (chain, 3, 3, 2), (chain, 1, 1, 0),
              (free, None, 0, 0), (free, 0, 0, 1)]
    for k, (status, lifted, aimed, collateral) in enumerate(script):
        scores.add(judge_pick(status, 0, lifted, aimed), collateral=collateral, sim_time=0.5 + k,
                   target_in_box=k == len(script) - 1)
    assert scores.num_picks == 6
    assert scores.failed_picks == 2
    assert scores.unnecessary_picks == 1
    assert scores.premature_target_picks == 1  # the failed pick at the free target is not premature
    assert scores.collateral == 3
    assert scores.sim_time == pytest.approx(0.5 * 6 + 15)
    assert scores.success and not scores.order_correct
    d = scores.to_dict()
    assert (d["num_picks"], d["failed_picks"], d["unnecessary_picks"], d["premature_target_picks"],
            d["collateral"], d["success"], d["order_correct"]) == (6, 2, 1, 1, 3, True, False)


def test_a_broken_order_stays_broken_after_correct_picks():
    chain, free = _chain_status(), _free_target_status()
    scores = EpisodeScores()
    scores.add(judge_pick(chain, 0, 3, 3), 0, 1.0, False)  # unnecessary: breaks the order
    scores.add(judge_pick(chain, 0, 2, 2), 0, 1.0, False)  # required
    scores.add(judge_pick(chain, 0, 1, 1), 0, 1.0, False)  # required
    scores.add(judge_pick(free, 0, 0, 0), 0, 1.0, True)
    assert scores.success and not scores.order_correct


def test_picks_at_a_free_target_are_never_premature():
    free = _free_target_status()
    scores = EpisodeScores()
    scores.add(judge_pick(free, 0, None, 0), 0, 1.0, False)  # failed at the free target
    scores.add(judge_pick(free, 0, 0, 0), 0, 1.0, True)
    assert scores.premature_target_picks == 0 and scores.failed_picks == 1
    # a failed attempt at the free target is a target attempt, not a pick out of order
    assert scores.success and scores.order_correct


def test_a_pick_aimed_at_the_target_that_lifted_another_object_is_judged_by_what_it_lifted():
    status = _chain_status()
    stray = judge_pick(status, target=0, lifted=3, aimed_at=0)
    assert not stray.attempted_target and not stray.lifted_target and stray.unnecessary and not stray.failed
    required = judge_pick(status, target=0, lifted=1, aimed_at=0)
    assert not required.attempted_target and required.required and not required.breaks_order
    scores = EpisodeScores()
    scores.add(stray, 0, 1.0, False)
    assert scores.premature_target_picks == 0 and scores.unnecessary_picks == 1


def test_the_target_is_occluded_when_it_has_an_occluder_whatever_its_ratio():
    """Occluded 20 % by one visible object (ratio below 0.3, one edge): occluded. Hidden 50 %
    where no instance is seen (e.g. under the bin's rim, no edge): not occluded."""
    h, w = 20, 40
    amodal = np.zeros((2, h, w), bool)
    amodal[0, 0:10, 0:10] = True
    amodal[1, 0:10, 8:20] = True
    visible = amodal.copy()
    visible[0, :, 8:10] = False  # 1 covers 20 % of 0
    status = _status(visible, amodal)
    assert status.occlusion_ratio[0] == pytest.approx(0.2) and status.occluders(0) == [1]
    judgement = judge_pick(status, target=0, lifted=0, aimed_at=0)
    assert judgement.target_occluded and judgement.breaks_order
    hidden = amodal[:1].copy()
    seen = hidden.copy()
    seen[0, :, 5:10] = False  # half hidden, by nothing perceived
    status = _status(seen, hidden)
    assert status.occlusion_ratio[0] == pytest.approx(0.5) and status.occluders(0) == []
    judgement = judge_pick(status, target=0, lifted=0, aimed_at=0)
    assert not judgement.target_occluded and not judgement.breaks_order
