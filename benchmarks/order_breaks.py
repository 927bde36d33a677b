"""Why picks break the picking order: every order-breaking pick of a policy, by cause, on the ground truth.

    python benchmarks/order_breaks.py --perception relook --episodes 40 --seed 1000
    python benchmarks/order_breaks.py --perception relook --weights OUT/best.pt --robot floating

Runs the benchmark's episodes (occluded targets, 10 objects) with one policy and perception and
judges each pick as the env scores it (:func:`pilepick.env.scoring.judge_pick`, on the ground
truth just before the pick). A pick that breaks the order is put in the first cause that holds:

* **target tried while occluded, occluders unseen**: the pick went for the target although it had
  occluders (lifting it, or aimed at it and lifting nothing), and the perceived target has no
  occluder in the perceived occlusion graph;
* **target tried while occluded, other**: the same, with perceived occluders (a gate, a wrong edge);
* **failed pick**: nothing was lifted (aimed elsewhere than the target);
* **target hidden entirely** / **target partly visible, not perceived**: an object that was not an
  obstacle was lifted while no perceived instance of the target's class overlaps the true target's
  visible mask (none at all, or one elsewhere), split by whether the target had any visible pixel
  (a wholly hidden target cannot be seen from the image; the oracle still knows where it is);
* **nothing perceived at the pixel**: the pick pixel lies in no perceived mask (the policy dug
  where perception saw nothing);
* **right object, wrong pixel**: the perceived mask under the pixel is mostly (> 50 %) a true
  obstacle's, yet another object was lifted (a mask spilled onto a neighbour);
* **wrong obstacle**: the planner's chosen object is not an obstacle of the target, split by why:
  **another detection taken for the target** (the most confident detection of the target's class,
  the one the planner works on, is not the one on the true target), **a false edge** (the chosen
  instance is an ancestor of the perceived target in the perceived graph: the target's predicted
  occluded mask reaches under an object that does not lie on it), **the target's mask spilled
  onto it** (the pick went for the perceived target, but its pixel lies on another object),
  **named by the occluded share or the doubt rule** (the instance the planner's
  ``OcclusionPolicy.covering`` or ``OcclusionPolicy.doubted`` gave the perceived target as its
  cover), or **other** (e.g. a pick elsewhere after failed ones).

The table counts picks per cause, and the episodes' success and order-correct rates. A last line
gives the true occlusion ratio of the target at each pick that tried it while occluded, and how
many of those targets were less occluded than the paper's demo gate (0.3: its planner picks such a
target; the env's order score still counts every occluder with r >= 0.1), and how many episodes
would keep the order if such targets counted as free.
"""

from __future__ import annotations

import argparse
import collections

import numpy as np

import pilepick  # noqa: F401  (MUJOCO_GL)
from common import rollout  # benchmarks/common.py
from pilepick.env.pilepick_env import EnvConfig, PilePickEnv
from pilepick.env.scoring import judge_pick
from pilepick.perception.registry import make_perception
from pilepick.policies.base import Policy
from pilepick.policies.planner import OcclusionPolicy
from pilepick.policies.registry import make_policy
from pilepick.policies.pixels import depth_image

CAUSES = ("failed pick", "target tried while occluded, occluders unseen", "target tried while occluded, other",
          "target hidden entirely", "target partly visible, not perceived", "nothing perceived at the pixel",
          "right object, wrong pixel", "wrong obstacle, another detection taken for the target",
          "wrong obstacle, a false edge", "wrong obstacle, the target's mask spilled onto it",
          "wrong obstacle, named by the occluded share or the doubt rule", "wrong obstacle, other")


#: The paper's demo picks a target less occluded than this (occlusion ratio, occluded / amodal area).
PAPER_GATE = 0.3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--perception", default="relook", help="a registered perception (default relook)")
    parser.add_argument("--weights", default=None, help="weights of a learned perception (default: the shipped ones)")
    parser.add_argument("--precision", default=None, help="a learned perception's precision (fp32, bf16)")
    parser.add_argument("--score-threshold", type=float, default=None,
                        help="a learned perception's score threshold (default: the one stored with the weights)")
    parser.add_argument("--find-target", action="store_true",
                        help="a relook perception reports its best guess of the target however weak")
    parser.add_argument("--occluded-bias", type=float, default=None,
                        help="added to a learned perception's occluded mask logit (default: the weights', 0)")
    parser.add_argument("--policy", default="occlusion", help="policy spec (default occlusion)")
    parser.add_argument("--episodes", type=int, default=40, help="episodes (default 40)")
    parser.add_argument("--seed", type=int, default=1000, help="seed of episode 0 (default 1000: the tuning range)")
    parser.add_argument("--robot", choices=("arm", "floating"), default="arm", help="arm (default) or floating cup")
    args = parser.parse_args()
    options = {k: v for k, v in (("weights", args.weights), ("precision", args.precision),
                                 ("score_threshold", args.score_threshold),
                                 ("occluded_bias", args.occluded_bias)) if v is not None}
    if args.find_target:
        options["find_target"] = True
    perception = make_perception(args.perception, **options)
    policy = make_policy(args.policy)
    env = PilePickEnv(EnvConfig(num_objects=10, difficulty="occluded", robot=args.robot))
    causes: collections.Counter[str] = collections.Counter()
    picks = successes = in_order = 0
    premature: list[float] = []  # the target's true occlusion ratio at each pick that tried it while occluded
    in_order_gated = 0  # episodes in order if a target under PAPER_GATE counted as free
    gated_ok = True
    try:
        for step in rollout(env, perception, policy, args.seed, args.episodes):
            cause = _judge(step.info, int(step.observation["target"]), step.perceived, step.action,
                           step.next_info["pick"], policy, depth_image(step.observation))
            picks += 1
            if cause is not None:
                causes[cause] += 1
            if cause in CAUSES[1:3]:
                truth = step.info["ground_truth"]
                premature.append(float(truth.occlusion.occlusion_ratio[step.info["target_index"]]))
                gated_ok &= premature[-1] < PAPER_GATE
            elif cause is not None:
                gated_ok = False
            if step.done:
                scores = step.next_info["scores"]
                successes += bool(scores["success"])
                in_order += bool(scores["order_correct"])
                in_order_gated += bool(scores["success"]) and gated_ok
                gated_ok = True
    finally:
        env.close()
    breaking = sum(causes.values())
    print(f"{args.policy} with {args.perception} perception, {args.robot}, episodes {args.seed}-"
          f"{args.seed + args.episodes - 1}: success {100 * successes / args.episodes:.0f} %, order-correct "
          f"{100 * in_order / args.episodes:.0f} %, {picks} picks, {breaking} breaking the order\n")
    print("| cause | picks | share |\n|---|---|---|")
    for cause in CAUSES:
        share = f"{100 * causes[cause] / breaking:.0f} %" if breaking else "-"
        print(f"| {cause} | {causes[cause]} | {share} |")
    if premature:
        print(f"\ntarget tried while occluded: {len(premature)} picks, the target's true occlusion ratio median "
              f"{np.median(premature):.2f} (range {min(premature):.2f}-{max(premature):.2f}); "
              f"{sum(r < PAPER_GATE for r in premature)} under the paper's demo gate of {PAPER_GATE}; with such "
              f"targets counted as free, {in_order_gated} of {args.episodes} episodes keep the order ({in_order})")


def _judge(info: dict, target_class: int, perceived, action: np.ndarray, pick,
           policy: Policy | None = None, depth: np.ndarray | None = None) -> str | None:
    """The cause of an order-breaking pick (module docstring), None for a pick that keeps the order.
    ``policy`` (an :class:`OcclusionPolicy`) and the observation's ``depth`` tell the covers its
    rules named; without them that cause is never given."""
    truth = info["ground_truth"]  # StateTruth: the objects in the bin, by position
    target = info["target_index"]
    positions = {int(index): p for p, index in enumerate(truth.indices)}
    row, col = int(action[0]), int(action[1])
    lifted = positions.get(pick.picked) if pick.picked is not None else None
    at_pixel = np.flatnonzero(truth.visible[:, row, col])
    judgement = judge_pick(truth.occlusion, target, lifted, int(at_pixel[0]) if len(at_pixel) else None)
    if not judgement.breaks_order:
        return None
    mine = _perceived_target(target_class, perceived, truth.visible[target])
    if judgement.attempted_target:
        occluders_seen = mine is not None and bool(perceived.status.ancestors(mine))
        return CAUSES[2] if occluders_seen else CAUSES[1]
    if judgement.failed:
        return CAUSES[0]
    if mine is None:
        return CAUSES[3] if not truth.visible[target].any() else CAUSES[4]
    under = [k for k, inst in enumerate(perceived.instances) if inst.visible[row, col]]
    if not under:
        return CAUSES[5]
    mask = perceived.instances[under[0]].visible
    obstacles = truth.occlusion.ancestors(target)
    if any(np.count_nonzero(mask & truth.visible[a]) > 0.5 * np.count_nonzero(mask) for a in obstacles):
        return CAUSES[6]
    if perceived.of_class(target_class)[0] != mine:  # the planner works on the most confident one
        return CAUSES[7]
    if set(under) & set(perceived.status.ancestors(mine)):
        return CAUSES[8]
    if mine in under:
        return CAUSES[9]
    named = (policy.covering(perceived, mine) + policy.doubted(perceived, mine, depth)
             if isinstance(policy, OcclusionPolicy) and depth is not None else [])
    return CAUSES[10] if set(under) & set(named) else CAUSES[11]


def _perceived_target(target_class: int, perceived, true_visible: np.ndarray) -> int | None:
    """The most confident perceived instance of the target's class overlapping the true target's
    visible mask, or None."""
    for k in perceived.of_class(target_class):
        if np.count_nonzero(perceived.instances[k].visible & true_visible):
            return k
    return None


if __name__ == "__main__":
    main()
