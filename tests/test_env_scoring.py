"""Scoring on hand-built occlusion graphs (masks drawn by hand, status from occlusion_status)."""

from __future__ import annotations

import numpy as np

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
