"""benchmarks/fuzz.py and benchmarks/soak.py run and report no bug on a short run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def _run(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(BENCHMARKS / script), *args], capture_output=True, text=True,
                          timeout=300, cwd=BENCHMARKS)


def test_fuzz_counts_every_outcome_and_finds_no_bug():
    proc = _run("fuzz.py", "--episodes", "1", "--invalid-per-step", "20", "--num-objects", "2")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "| after the end | 1 | EpisodeEndedError 1 |" in proc.stdout
    assert "state corrupted in 0 episode(s); bugs: 0" in proc.stdout


def test_soak_samples_memory_and_counts_exceptions():
    proc = _run("soak.py", "--episodes", "10", "--num-objects", "2", "--privileged", "no")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "10 episodes" in proc.stdout and "RSS (MB) by episode: 0: " in proc.stdout and ", 10: " in proc.stdout
    assert "exceptions: 0" in proc.stdout


def test_order_breaks_splits_a_wrong_obstacle_by_why_the_planner_chose_it():
    import types

    import numpy as np

    sys.path.insert(0, str(BENCHMARKS))
    from order_breaks import CAUSES, _judge

    from pilepick.perception.base import perceived_from_masks
    from pilepick.sim.occlusion import occlusion_status

    h, w = 20, 40
    amodal = np.zeros((3, h, w), bool)
    amodal[0, 5:15, 2:12] = True     # the target (class 7), under A's corner
    amodal[1, 2:8, 8:20] = True      # A (class 1): its true obstacle
    amodal[2, 5:15, 12:24] = True    # B (class 2): beside the target, on nothing
    amodal[1, 5:8, 12:20] = False    # A and B do not overlap
    visible = amodal.copy()
    visible[0] &= ~amodal[1]
    truth = types.SimpleNamespace(visible=visible, occlusion=occlusion_status(visible, amodal & ~visible),
                                  indices=np.array([10, 11, 12]))
    info = {"ground_truth": truth, "target_index": 0}
    pick_b = types.SimpleNamespace(picked=12)           # B was lifted: not an obstacle
    at_b = np.array([10, 20])                           # a pixel of B alone
    empty = np.zeros((h, w), bool)
    under_b = amodal[0] & amodal[2]                     # nothing: B's pixels next to the target
    under_b[5:15, 12:14] = True                         # the target's occluded mask reaching under B

    def perceived(target_score: float, decoy_score: float, target_occluded: np.ndarray):
        decoy = np.zeros((h, w), bool)
        decoy[16:19, 30:38] = True                      # a detection of the target's class elsewhere
        return perceived_from_masks(np.array([7, 2, 7]), np.array([target_score, 0.9, decoy_score]),
                                    np.array([visible[0], visible[2], decoy]),
                                    np.array([target_occluded, empty, empty]))

    # the planner worked on the decoy, the more confident detection of the target's class
    assert _judge(info, 7, perceived(0.5, 0.8, empty), at_b, pick_b) == CAUSES[7]
    # it worked on the true target, whose predicted occluded mask reaches under B: a false edge
    assert _judge(info, 7, perceived(0.8, 0.5, under_b), at_b, pick_b) == CAUSES[8]
    # no edge to B: another reason
    assert _judge(info, 7, perceived(0.8, 0.5, empty), at_b, pick_b) == CAUSES[11]
    # a doubtful target (score 0.5 < the default doubt 0.7) beside B standing higher: B named by the rule
    from pilepick.policies.planner import OcclusionPolicy

    depth = np.full((h, w), 1.0, np.float32)
    depth[visible[0]], depth[visible[1]], depth[visible[2]] = 0.95, 0.90, 0.92
    doubtful = perceived(0.5, 0.3, empty)
    assert OcclusionPolicy().doubted(doubtful, 0, depth) == [1]
    assert _judge(info, 7, doubtful, at_b, pick_b, OcclusionPolicy(), depth) == CAUSES[10]
    assert _judge(info, 7, doubtful, at_b, pick_b, OcclusionPolicy(doubt=None), depth) == CAUSES[11]
    assert _judge(info, 7, doubtful, at_b, pick_b) == CAUSES[11]
    # the target's predicted mask spilled onto B, and the pick pixel landed there
    spilled = visible[0] | visible[2]
    spill = perceived_from_masks(np.array([7, 2]), np.array([0.8, 0.9]), np.array([spilled, visible[2]]),
                                 np.array([empty, empty]))
    assert _judge(info, 7, spill, at_b, pick_b) == CAUSES[9]
    # lifting A, a true obstacle, keeps the order
    assert _judge(info, 7, perceived(0.8, 0.5, empty), np.array([3, 15]), types.SimpleNamespace(picked=11)) is None
