"""When the planner would pick a perceived target that has no perceived occluder: is it truly
occluded, and what would a planner option do there? A table by option, on the ground truth.

    python experiments/unseen_occluders.py --episodes 80 --seed 1000
    python experiments/unseen_occluders.py --weights OUT/best.pt --shares 0.02,0.04,0.06
    python experiments/unseen_occluders.py --shares "" --policies occlusion:occluded_share=0.04,target_gate=0.3

Runs the benchmark's episodes (occluded targets, 10 objects, arm) with the occlusion-aware planner
and a learned perception. At each state where the perceived target has no ancestor in the perceived
graph (so the plain planner picks the target), it asks each option (``OcclusionPolicy
(occluded_share=S, doubt=None)`` for each S of ``--shares``, and each policy spec of ``--policies``,
with the planner's defaults for what it does not set) for its choice and judges it on the ground
truth of that moment:

* the target truly occluded, and the option picks a true obstacle: **cleared**; another object:
  **wrong**; the target anyway: **missed** (a premature target pick);
* the target truly free, and the option picks something else: **false** (an unnecessary pick).

**breaks** = wrong + missed + false: the picks at these states that break the order ("off" is the
plain planner: every truly occluded target missed). A perceived instance is matched to the object
holding most of its visible pixels. Below the table: the perceived target's detection score at
these states, for the truly occluded targets and the free ones (what ``doubt`` reads).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import pilepick  # noqa: F401  (MUJOCO_GL)
from pilepick.env.pilepick_env import EnvConfig, PilePickEnv
from pilepick.perception.base import Perceived
from pilepick.perception.registry import make_perception
from pilepick.core.spec import split_spec_list
from pilepick.policies.choices import target_instance
from pilepick.policies.planner import OcclusionPolicy
from pilepick.policies.registry import make_policy

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from common import rollout  # noqa: E402  (benchmarks/common.py)

OUTCOMES = ("cleared", "wrong", "missed", "false")


def matched_object(mask: np.ndarray, truth_visible: np.ndarray) -> int:
    """Index of the ground-truth object holding most of ``mask``'s pixels ((H, W) bool against
    (N, H, W) bool), or -1 when it holds none."""
    votes = (truth_visible & mask[None]).reshape(len(truth_visible), -1).sum(axis=1)
    return int(np.argmax(votes)) if votes.size and votes.max() > 0 else -1


def judge(choice: int | None, target: int, perceived: Perceived, truth, truth_target: int) -> str | None:
    """The outcome (one of :data:`OUTCOMES`) of the option's choice at a state, or None when a truly
    free target is picked (nothing breaks)."""
    occluded = bool(truth.occlusion.occluders(truth_target))
    if choice is None or choice == target:
        return "missed" if occluded else None
    if not occluded:
        return "false"
    obj = matched_object(perceived.instances[choice].visible, truth.visible)
    return "cleared" if obj in truth.occlusion.ancestors(truth_target) else "wrong"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--perception", default="relook", help="a registered learned perception (default relook)")
    parser.add_argument("--weights", default=None, help="its weights (default: the shipped ones)")
    parser.add_argument("--shares", default="0.01,0.02,0.03,0.04,0.05,0.06,0.08",
                        help="comma-separated occluded_share values to judge")
    parser.add_argument("--policies", default="",
                        help="occlusion-policy specs to judge as well, comma-separated (e.g. "
                             "occlusion:occluded_share=0.04,target_gate=0.3)")
    parser.add_argument("--episodes", type=int, default=80, help="episodes (default 80)")
    parser.add_argument("--seed", type=int, default=1000, help="seed of episode 0 (default 1000: the tuning range)")
    args = parser.parse_args()
    shares = [float(s) for s in args.shares.split(",") if s.strip()]
    perception = make_perception(args.perception, threads=1, weights=args.weights)
    planner = OcclusionPolicy(occluded_share=None, doubt=None)  # "off": the graph alone
    options: dict[object, OcclusionPolicy] = {s: OcclusionPolicy(occluded_share=s, doubt=None) for s in shares}
    for spec in split_spec_list(args.policies):
        policy = make_policy(spec)
        if not isinstance(policy, OcclusionPolicy):
            parser.error(f"--policies takes occlusion-policy specs, got {spec!r}")
        options[spec] = policy
    counts = {s: dict.fromkeys(OUTCOMES, 0) for s in ["off", *options]}
    states = occluded_states = 0
    scores: dict[bool, list[float]] = {True: [], False: []}  # the target's score, by truly occluded
    env = PilePickEnv(EnvConfig(num_objects=10, difficulty="occluded", robot="arm"))
    try:
        for step in rollout(env, perception, planner, args.seed, args.episodes):
            obs, perceived = step.observation, step.perceived
            target = target_instance(obs, perceived)
            if target is None or perceived.status.ancestors(target, max_depth=planner.max_depth):
                continue
            truth, truth_target = step.info["ground_truth"], int(step.info["target_index"])
            states += 1
            occluded = bool(truth.occlusion.occluders(truth_target))
            occluded_states += occluded
            scores[occluded].append(float(perceived.instances[target].score or 0.0))
            for share, policy in [("off", planner), *options.items()]:
                outcome = judge(policy.choose(obs, perceived), target, perceived, truth, truth_target)
                if outcome is not None:
                    counts[share][outcome] += 1
    finally:
        env.close()
    print(f"episodes {args.seed}-{args.seed + args.episodes - 1}: {states} states where the planner would pick the "
          f"perceived target with no perceived occluder; {occluded_states} of them truly occluded\n")
    print("| option | cleared | wrong | missed | false | breaks |")
    print("|---|---|---|---|---|---|")
    for share, c in counts.items():
        print(f"| {share} | {c['cleared']} | {c['wrong']} | {c['missed']} | {c['false']} | "
              f"{c['wrong'] + c['missed'] + c['false']} |")
    print("\nthe perceived target's score at these states, median [10th, 90th percentile]:")
    for occluded, name in ((True, "truly occluded"), (False, "free")):
        if scores[occluded]:
            low, mid, high = np.percentile(scores[occluded], [10, 50, 90])
            print(f"- {name} ({len(scores[occluded])} states): {mid:.2f} [{low:.2f}, {high:.2f}]")


if __name__ == "__main__":
    main()
