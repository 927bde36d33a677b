"""pilepick.bench.order_breaks: each cause of an order-breaking pick on hand-made scenes, the
per-policy summary of episode rows, and ``pilepick bench --order-breaks`` end to end."""

from __future__ import annotations

import json
import types
from pathlib import Path

import numpy as np
import pytest

from pilepick.bench.order_breaks import (CAUSES, PAPER_GATE, order_break_cause, order_breaks_table, pick_judgement,
                                         summarise_order_breaks)
from pilepick.cli import main
from pilepick.core.errors import InvalidArgumentError
from pilepick.perception.base import perceived_from_masks
from pilepick.policies.planner import OcclusionPolicy
from pilepick.sim.occlusion import occlusion_status

H, W = 20, 40
TARGET_CLASS = 7


def _scene(target_hidden: bool = False) -> tuple[dict, np.ndarray, np.ndarray]:
    """``(info before the pick, amodal, visible)``: the target T (class 7, scene index 10) under A's
    corner (class 1, index 11: its one obstacle); B (class 2, index 12) beside T, on nothing."""
    amodal = np.zeros((3, H, W), bool)
    amodal[0, 5:15, 2:12] = True
    amodal[1, 2:8, 8:20] = True
    amodal[2, 5:15, 12:24] = True
    amodal[1, 5:8, 12:20] = False  # A and B do not overlap
    visible = amodal.copy()
    visible[0] &= ~amodal[1]
    if target_hidden:
        visible[0] = False
    truth = types.SimpleNamespace(visible=visible, occlusion=occlusion_status(visible, amodal & ~visible),
                                  indices=np.array([10, 11, 12]))
    return {"ground_truth": truth, "target_index": 0}, amodal, visible


EMPTY = np.zeros((H, W), bool)
AT_B = np.array([10, 20])      # a pixel of B alone
AT_T = np.array([10, 5])       # a visible pixel of the target
AT_A = np.array([3, 15])       # a pixel of A
LIFT = {name: types.SimpleNamespace(picked=index) for name, index in (("T", 10), ("A", 11), ("B", 12), ("none", None))}


def _perceived(masks: list[np.ndarray], classes: list[int], scores: list[float] | None = None,
               occluded: list[np.ndarray] | None = None):
    n = len(masks)
    return perceived_from_masks(np.array(classes), np.array(scores or [0.9] * n), np.array(masks),
                                np.array(occluded or [EMPTY] * n))


def test_a_pick_at_the_target_or_that_lifts_nothing():
    info, amodal, visible = _scene()
    seen = _perceived([visible[0], visible[1], visible[2]], [7, 1, 2])  # no predicted occluded mask: no edges
    assert order_break_cause(info, TARGET_CLASS, seen, AT_T, LIFT["T"]) == CAUSES[1]  # occluders unseen
    assert order_break_cause(info, TARGET_CLASS, seen, AT_T, LIFT["none"]) == CAUSES[1]  # aimed at it, failed
    under_a = _perceived([visible[0], visible[1], visible[2]], [7, 1, 2],
                         occluded=[amodal[0] & amodal[1], EMPTY, EMPTY])
    assert order_break_cause(info, TARGET_CLASS, under_a, AT_T, LIFT["T"]) == CAUSES[2]  # seen, picked anyway
    assert order_break_cause(info, TARGET_CLASS, seen, AT_B, LIFT["none"]) == CAUSES[0]  # failed elsewhere
    assert order_break_cause(info, TARGET_CLASS, seen, AT_A, LIFT["A"]) is None  # the true obstacle first


def test_a_wrong_object_lifted_when_the_target_or_the_pixel_is_not_perceived():
    hidden_info, _, hidden_visible = _scene(target_hidden=True)
    no_target = _perceived([hidden_visible[1], hidden_visible[2]], [1, 2])
    assert order_break_cause(hidden_info, TARGET_CLASS, no_target, AT_B, LIFT["B"]) == CAUSES[3]
    info, _, visible = _scene()
    elsewhere = EMPTY.copy()
    elsewhere[16:19, 30:38] = True  # a detection of the target's class off the target
    assert order_break_cause(info, TARGET_CLASS, _perceived([elsewhere, visible[2]], [7, 2]), AT_B,
                             LIFT["B"]) == CAUSES[4]
    assert order_break_cause(info, TARGET_CLASS, _perceived([visible[0], visible[1]], [7, 1]), AT_B,
                             LIFT["B"]) == CAUSES[5]  # B perceived nowhere
    spilled_a = visible[1].copy()
    spilled_a[9:12, 19:23] = True   # A's mask (48 pixels) spilled onto 12 of B's, under the pick pixel
    assert order_break_cause(info, TARGET_CLASS, _perceived([spilled_a, visible[0]], [1, 7]), AT_B,
                             LIFT["B"]) == CAUSES[6]


def test_a_wrong_obstacle_is_split_by_why_the_planner_chose_it():
    info, amodal, visible = _scene()
    under_b = EMPTY.copy()
    under_b[5:15, 12:14] = True  # the target's predicted occluded mask reaching under B

    def perceived(target_score: float, decoy_score: float, target_occluded: np.ndarray):
        decoy = EMPTY.copy()
        decoy[16:19, 30:38] = True  # a detection of the target's class elsewhere
        return _perceived([visible[0], visible[2], decoy], [7, 2, 7], [target_score, 0.9, decoy_score],
                          [target_occluded, EMPTY, EMPTY])

    # the planner worked on the decoy, the more confident detection of the target's class
    assert order_break_cause(info, TARGET_CLASS, perceived(0.5, 0.8, EMPTY), AT_B, LIFT["B"]) == CAUSES[7]
    # it worked on the true target, whose predicted occluded mask reaches under B: a false edge
    assert order_break_cause(info, TARGET_CLASS, perceived(0.8, 0.5, under_b), AT_B, LIFT["B"]) == CAUSES[8]
    assert order_break_cause(info, TARGET_CLASS, perceived(0.8, 0.5, EMPTY), AT_B, LIFT["B"]) == CAUSES[11]
    # a doubtful target (score 0.5 < the default doubt 0.7) beside B standing higher: B named by the rule
    depth = np.full((H, W), 1.0, np.float32)
    depth[visible[0]], depth[visible[1]], depth[visible[2]] = 0.95, 0.90, 0.92
    doubtful = perceived(0.5, 0.3, EMPTY)
    assert OcclusionPolicy().doubted(doubtful, 0, depth) == [1]
    assert order_break_cause(info, TARGET_CLASS, doubtful, AT_B, LIFT["B"], OcclusionPolicy(), depth) == CAUSES[10]
    assert order_break_cause(info, TARGET_CLASS, doubtful, AT_B, LIFT["B"], OcclusionPolicy(doubt=None),
                             depth) == CAUSES[11]
    assert order_break_cause(info, TARGET_CLASS, doubtful, AT_B, LIFT["B"]) == CAUSES[11]  # no policy given
    # the target's predicted mask spilled onto B, and the pick pixel landed there
    spill = _perceived([visible[0] | visible[2], visible[2]], [7, 2], [0.8, 0.9])
    assert order_break_cause(info, TARGET_CLASS, spill, AT_B, LIFT["B"]) == CAUSES[9]


def test_pick_judgement_records_the_cause_and_the_targets_true_occlusion():
    info, _, visible = _scene()
    seen = _perceived([visible[0], visible[1], visible[2]], [7, 1, 2])
    obs = {"target": TARGET_CLASS, "depth": np.ones((H, W, 1), np.float32)}
    judged = pick_judgement(obs, info, seen, AT_T, LIFT["T"], OcclusionPolicy())
    ratio = info["ground_truth"].occlusion.occlusion_ratio[0]
    assert judged == {"order_break": CAUSES[1], "target_occlusion": pytest.approx(float(ratio))} and 0 < ratio < 1
    assert pick_judgement(obs, {}, seen, AT_T, LIFT["T"], OcclusionPolicy()) == {"order_break": None,
                                                                                "target_occlusion": None}


def _row(policy: str, episode: int, success: bool, order: bool, picks: list[tuple[str | None, float]]):
    return types.SimpleNamespace(policy=policy, episode=episode, scores={"success": success, "order_correct": order},
                                 picks=[{"order_break": c, "target_occlusion": r} for c, r in picks])


def test_the_summary_counts_causes_and_the_episodes_the_papers_gate_would_keep():
    rows = [_row("occlusion", 0, True, True, [(None, 0.5), (None, 0.0)]),
            _row("occlusion", 1, True, False, [(CAUSES[1], 0.2), (None, 0.2)]),          # under the gate: kept
            _row("occlusion", 2, True, False, [(CAUSES[2], 0.4)]),                       # over it
            _row("occlusion", 3, False, False, [(CAUSES[0], 0.5), (CAUSES[1], 0.1)]),    # failed episode
            _row("greedy", 0, True, False, [(CAUSES[1], 0.6)])]
    s = summarise_order_breaks(rows, "occlusion")
    assert (s.episodes, s.successes, s.in_order, s.picks, s.breaking) == (4, 3, 1, 7, 4)
    assert s.causes[CAUSES[1]] == 2 and s.causes[CAUSES[2]] == 1 and s.causes[CAUSES[0]] == 1
    assert list(s.causes) == list(CAUSES) and s.tried_ratios == (0.2, 0.4, 0.1)
    assert s.in_order_gated == 2  # episode 0 as it was, and episode 1 under the gate of 0.3
    assert PAPER_GATE == 0.3 and s.to_dict()["breaking"] == 4
    table = order_breaks_table([s, summarise_order_breaks(rows, "greedy")])
    assert "| cause | occlusion | greedy |" in table
    assert f"| {CAUSES[1]} | 2 (50 %) | 1 (100 %) |" in table
    assert "| **breaking the order** | 4 of 7 picks | 1 of 1 picks |" in table
    assert "with such targets counted as free, 2 of 4 episodes keep the order (1)" in table
    with pytest.raises(InvalidArgumentError, match="'height'"):
        summarise_order_breaks(rows, "height")
    old = types.SimpleNamespace(policy="occlusion", episode=0, scores={}, picks=[{"picked": "x"}])
    with pytest.raises(InvalidArgumentError, match="records no order judgement"):
        summarise_order_breaks([old], "occlusion")


def test_bench_order_breaks_prints_and_writes_the_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    out = tmp_path / "bench"
    assert main(["bench", "--episodes", "1", "--policies", "greedy", "--robot", "floating", "--num-objects", "3",
                 "--no-gifs", "--workers", "1", "--order-breaks", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "where the order breaks" in text and "| cause | greedy |" in text
    results = json.loads((out / "results.json").read_text())
    (summary,) = results["order_breaks"]
    picks = results["episodes"][0]["picks"]
    assert summary["picks"] == len(picks) and set(summary["causes"]) == set(CAUSES)
    assert summary["breaking"] == sum(p["order_break"] is not None for p in picks)
    assert all(p["order_break"] in (None, *CAUSES) and 0.0 <= p["target_occlusion"] <= 1.0 for p in picks)
    # the env's own score agrees: a successful episode keeps the order exactly when no pick broke it
    scores = results["episodes"][0]["scores"]
    assert scores["order_correct"] == (scores["success"] and summary["breaking"] == 0)
    assert "## Where the order breaks" in (out / "results.md").read_text()
