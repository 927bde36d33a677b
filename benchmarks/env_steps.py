"""Steps per second of PilePick-v0 with and without privileged info, and the bytes of each step.

Usage:
    python benchmarks/env_steps.py [--episodes 3] [--robot floating] [--seed 0]

Each configuration runs the same seeded episodes with the same random pixels (aimed at the
source bin), one process. ``privileged=True`` (the default) renders the full ground truth
(visible and amodal masks of every object) after each pick and puts it in ``info``;
``privileged=False`` renders only the RGB and depth of the observation. "info bytes" is the size
of the pickled ``info`` of a step, what a vector env sends through its pipes besides the
observation. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import pickle
import statistics
import time

import numpy as np

import pilepick  # noqa: F401  (headless default, registration)
from pilepick.env import PilePickEnv
from common import run_script  # (beside this script)


def run(privileged: bool, robot: str, episodes: int, seed: int) -> dict:
    env = PilePickEnv(robot=robot, privileged=privileged)
    rng = np.random.default_rng(seed)
    step_times, info_bytes, obs_bytes, picks = [], [], [], 0
    for episode in range(episodes):
        obs, info = env.reset(seed=seed + episode)
        rows, cols = np.nonzero(obs["bin_mask"])
        done = False
        while not done:
            k = int(rng.integers(len(rows)))
            t0 = time.perf_counter()
            obs, _, terminated, truncated, info = env.step(np.array([rows[k], cols[k]]))
            step_times.append(time.perf_counter() - t0)
            info_bytes.append(len(pickle.dumps(info)))
            obs_bytes.append(len(pickle.dumps(obs)))
            picks += 1
            done = terminated or truncated
    env.close()
    return {"privileged": privileged, "steps": picks, "steps_per_s": picks / sum(step_times),
            "median_step_ms": 1000 * statistics.median(step_times),
            "info_kb": statistics.median(info_bytes) / 1024, "obs_kb": statistics.median(obs_bytes) / 1024}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--robot", choices=("arm", "floating"), default="floating")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"robot {args.robot}, {args.episodes} episodes of 10 objects, same seeds and pixels\n")
    print("| privileged | steps | steps/s | median step (ms) | info per step (KB) | observation per step (KB) |")
    print("|---|---|---|---|---|---|")
    for privileged in (True, False):
        r = run(privileged, args.robot, args.episodes, args.seed)
        print(f"| {r['privileged']} | {r['steps']} | {r['steps_per_s']:.1f} | {r['median_step_ms']:.0f} | "
              f"{r['info_kb']:.0f} | {r['obs_kb']:.0f} |")


if __name__ == "__main__":
    run_script(main)
