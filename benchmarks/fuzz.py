"""Fuzz test of PilePick-v0's step(): random valid and invalid actions, counted by outcome.

Usage:
    python benchmarks/fuzz.py [--episodes 20] [--invalid-per-step 5] [--seed 0]

In each seeded episode, before every valid pick (a random pixel of the image), the fuzzer sends
``--invalid-per-step`` invalid actions drawn from the kinds below, and after the episode's end
one more valid action. Outcomes per kind: ``accepted`` (step returned: for an invalid kind, a
bug), ``InvalidArgumentError`` / ``EpisodeEndedError`` (the named errors expected), or the type
of any other exception (a bug). An invalid action must also leave the state alone: each
episode's observations, rewards and scores are compared with a replay of its valid actions
alone ("state corrupted" counts the episodes that differ). Exits 1 on any bug.
"""

from __future__ import annotations

import argparse
from collections import Counter, defaultdict
from collections.abc import Callable

import numpy as np

import pilepick  # noqa: F401  (headless default, registration)
from pilepick.env import PilePickEnv
from common import run_script  # (beside this script)

H, W = 240, 320
Gen = np.random.Generator
INVALID: dict[str, Callable[[Gen], object]] = {
    "row out of range": lambda r: np.array([int(r.integers(H, 10**6)), int(r.integers(W))]),
    "col out of range": lambda r: np.array([int(r.integers(H)), int(r.integers(W, 10**6))]),
    "negative": lambda r: np.array([-int(r.integers(1, 10**6)), int(r.integers(W))]),
    "huge int": lambda r: [2**70, 3],
    "float": lambda r: r.uniform(0, 200, 2),
    "nan": lambda r: np.array([np.nan, 1.0]),
    "bool": lambda r: [bool(r.integers(2)), int(r.integers(W))],
    "bool array": lambda r: r.integers(0, 2, 2).astype(bool),
    "timedelta64": lambda r: np.array([np.timedelta64(int(r.integers(H)), "s"), np.timedelta64(3, "s")]),
    "wrong length": lambda r: r.integers(0, H, int(r.choice([0, 1, 3, 4]))),
    "2-d": lambda r: r.integers(0, H, (2, 2)),
    "ragged": lambda r: [[1, 2], [3]],
    "string": lambda r: "12",
    "None": lambda r: None,
    "dict": lambda r: {"row": 1, "col": 2},
    "object array": lambda r: np.array([1, 2], dtype=object),
    "complex": lambda r: np.array([1 + 1j, 2]),
}


def _outcome(env: PilePickEnv, action: object) -> tuple[str, tuple | None]:
    try:
        result = env.step(action)
    except Exception as exc:  # noqa: BLE001 - the fuzzer classifies every exception
        return type(exc).__name__, None
    return "accepted", result


def _trace(result: tuple) -> list:
    obs, reward, terminated, truncated, info = result
    return [obs["rgb"].tobytes(), obs["depth"].tobytes(), reward, terminated, truncated, info["scores"]]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--invalid-per-step", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--num-objects", type=int, default=4)
    args = parser.parse_args()
    env = PilePickEnv(robot="floating", num_objects=args.num_objects)
    replay = PilePickEnv(robot="floating", num_objects=args.num_objects)
    rng = np.random.default_rng(args.seed)
    counts: dict[str, Counter[str]] = defaultdict(Counter)
    corrupted = 0
    for episode in range(args.episodes):
        env.reset(seed=args.seed + episode)
        valid, trace, done = [], [], False
        while not done:
            for _ in range(args.invalid_per_step):
                kind = str(rng.choice(list(INVALID)))
                counts[kind][_outcome(env, INVALID[kind](rng))[0]] += 1
            action = np.array([int(rng.integers(H)), int(rng.integers(W))])
            outcome, result = _outcome(env, action)
            counts["valid pixel"][outcome] += 1
            if result is None:
                break
            valid.append(action)
            trace += _trace(result)
            done = result[2] or result[3]
        counts["after the end"][_outcome(env, np.array([100, 100]))[0]] += 1
        replay.reset(seed=args.seed + episode)
        corrupted += trace != [x for a in valid for x in _trace(replay.step(a))]
    expected = {"valid pixel": "accepted", "after the end": "EpisodeEndedError"}
    bugs = corrupted
    print(f"{args.episodes} episodes, seed {args.seed}\n")
    print("| action kind | sent | outcomes |\n|---|---|---|")
    for kind in ["valid pixel", *INVALID, "after the end"]:
        c = counts.get(kind, Counter())
        bugs += sum(n for o, n in c.items() if o != expected.get(kind, "InvalidArgumentError"))
        print(f"| {kind} | {sum(c.values())} | {', '.join(f'{o} {n}' for o, n in c.most_common())} |")
    invalid = sum(sum(counts[k].values()) for k in INVALID)
    print(f"\n{invalid} invalid actions, {sum(counts['valid pixel'].values())} valid ones; "
          f"state corrupted in {corrupted} episode(s); bugs: {bugs}")
    return 1 if bugs else 0


if __name__ == "__main__":
    run_script(main)
