"""Soak test of PilePick-v0: many episodes in one process, memory every 10 episodes, every exception.

Usage:
    python benchmarks/soak.py [--episodes 200] [--seconds 0] [--robot floating] [--privileged yes|no]

Runs seeded episodes (seed 0, 1, ...) with random pixels of the source bin until ``--episodes``
are done (or ``--seconds`` have passed, when given), and records the resident set size (RSS,
from /proc/self/statm) every 10 episodes and any exception (counted by type; the run goes on
with the next episode). Prints the RSS samples, the memory growth per episode (a least-squares
slope over the samples after the first, so start-up allocations do not count) and the
exception counts; exits 1 when an exception occurred.
"""

from __future__ import annotations

import argparse
import os
import time
from collections import Counter

import numpy as np

import pilepick  # noqa: F401  (headless default, registration)
from pilepick.env import PilePickEnv
from common import run_script  # (beside this script)


def rss_mb() -> float:
    """Resident set size of this process, MB."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def episode(env: PilePickEnv, seed: int, rng: np.random.Generator) -> int:
    """One episode with random pixels of the source bin; returns its number of picks."""
    obs, _ = env.reset(seed=seed)
    rows, cols = np.nonzero(obs["bin_mask"])
    picks = 0
    while True:
        k = int(rng.integers(len(rows)))
        _, _, terminated, truncated, _ = env.step(np.array([rows[k], cols[k]]))
        picks += 1
        if terminated or truncated:
            return picks


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seconds", type=float, default=0.0, help="stop after this long instead (0: off)")
    parser.add_argument("--robot", choices=("arm", "floating"), default="floating")
    parser.add_argument("--num-objects", type=int, default=6)
    parser.add_argument("--privileged", choices=("yes", "no"), default="yes")
    args = parser.parse_args()
    env = PilePickEnv(robot=args.robot, num_objects=args.num_objects, privileged=args.privileged == "yes")
    rng = np.random.default_rng(0)
    errors: Counter[str] = Counter()
    samples: list[tuple[int, float]] = [(0, rss_mb())]
    t0, done, picks = time.perf_counter(), 0, 0
    while (time.perf_counter() - t0 < args.seconds) if args.seconds else done < args.episodes:
        try:
            picks += episode(env, done, rng)
        except Exception as exc:  # noqa: BLE001 - a soak test counts every exception
            errors[f"{type(exc).__name__}: {exc}"[:200]] += 1
        done += 1
        if done % 10 == 0:
            samples.append((done, rss_mb()))
    env.close()
    wall = time.perf_counter() - t0
    print(f"{done} episodes ({picks} picks) in {wall:.0f} s, robot {args.robot}, {args.num_objects} objects, "
          f"privileged {args.privileged}")
    print("RSS (MB) by episode: " + ", ".join(f"{n}: {mb:.1f}" for n, mb in samples))
    later = samples[1:]
    if len(later) >= 2:
        slope = np.polyfit([n for n, _ in later], [mb for _, mb in later], 1)[0]
        print(f"RSS growth after episode {later[0][0]}: {slope:.4f} MB per episode")
    print(f"exceptions: {sum(errors.values())}" + "".join(f"\n  {n} x {e}" for e, n in errors.most_common()))
    return 1 if errors else 0


if __name__ == "__main__":
    run_script(main)
