"""How often each dig rule removes a true obstacle of a target it does not see, on the ground truth.

    python experiments/dig_rules.py --episodes 400 --seed 1000
    python experiments/dig_rules.py --episodes 400 --seed 5000

When perception misses the target, the occlusion-aware planner digs
(:class:`~pilepick.policies.planner.OcclusionPolicy`'s ``dig``). This script takes the first state of
the benchmark's episodes (occluded targets, 10 objects), leaves the target out of the exact masks
(as if perception had missed it, every other object perceived perfectly) and asks each rule which
object it would pick. A pick is *required* when the object is an ancestor of the target in the
ground-truth occlusion graph (the env's :func:`~pilepick.env.scoring.judge_pick`). Rows split the
states by whether the target has any visible pixel: a wholly hidden target cannot be seen by any
perception. ``random`` is the share of the visible objects that are required, the expected rate of
a random pick.

The rates are an upper bound for learned perception, whose masks and occlusion edges are
imperfect; ``pilepick bench --policies occlusion:dig=largest`` measures the rule in episodes.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import numpy as np

import pilepick  # noqa: F401  (MUJOCO_GL)
from pilepick.env.pilepick_env import EnvConfig, PilePickEnv
from pilepick.perception.base import Perceived, perceived_from_masks
from pilepick.policies.choices import highest, largest_free
from pilepick.policies.pixels import depth_image

#: rule name -> (perceived, depth) -> chosen instance (or None)
RULES: dict[str, Callable[[Perceived, np.ndarray], int | None]] = {
    "highest (dig=highest)": highest,
    "largest unoccluded (dig=largest)": lambda perceived, depth: largest_free(perceived),
}


def state_rates(obs: dict, info: dict) -> tuple[bool, dict[str, float]] | None:
    """(target hidden, {rule: 1.0 if its choice is required else 0.0, "random": share required}) for
    one state with the target left out; None when no other object is visible."""
    truth, target = info["ground_truth"], int(info["target_index"])
    ancestors = set(truth.occlusion.ancestors(target))
    keep = [k for k in range(len(truth.class_ids)) if k != target and truth.visible[k].any()]
    if not keep:
        return None
    perceived = perceived_from_masks(truth.class_ids[keep], np.ones(len(keep)), truth.visible[keep],
                                     truth.occluded[keep])
    depth = depth_image(obs)
    rates = {}
    for name, rule in RULES.items():
        choice = rule(perceived, depth)
        rates[name] = float(choice is not None and keep[choice] in ancestors)
    rates["random"] = len(ancestors & set(keep)) / len(keep)
    return not truth.visible[target].any(), rates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=400, help="episodes (first states) to judge (default 400)")
    parser.add_argument("--seed", type=int, default=1000, help="seed of episode 0 (default 1000: the tuning range)")
    args = parser.parse_args()
    env = PilePickEnv(EnvConfig(num_objects=10, difficulty="occluded", robot="floating"))
    rows: dict[str, list[dict[str, float]]] = {"hidden entirely": [], "partly visible": []}
    try:
        for episode in range(args.episodes):
            obs, info = env.reset(seed=args.seed + episode)
            judged = state_rates(obs, info)
            if judged is not None:
                rows["hidden entirely" if judged[0] else "partly visible"].append(judged[1])
    finally:
        env.close()
    names = [*RULES, "random"]
    print(f"episodes {args.seed}-{args.seed + args.episodes - 1}: share of dig picks that remove a true obstacle "
          "of the target (target left out of the exact masks)\n")
    print("| target | states | " + " | ".join(names) + " |")
    print("|---|---|" + "---|" * len(names))
    for label, states in [*rows.items(), ("all", rows["hidden entirely"] + rows["partly visible"])]:
        cells = [f"{100 * np.mean([s[n] for s in states]):.0f} %" if states else "-" for n in names]
        print(f"| {label} | {len(states)} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
