"""Overhead of the Ray backend against the local one on the same episodes, back to back.

    python benchmarks/ray_overhead.py [--episodes 40] [--robot floating] [--workers N]

Runs the same benchmark (4 policies x ``--episodes``, 10 objects, occluded targets) on the local
backend (worker processes) and on the ray backend (a Ray instance started on this machine for the
run, its start included in the time), checks that the results are equal (every summary field but
the timings) and prints both wall times, their ratio and the load average before and after.
"""

from __future__ import annotations

import argparse
import os
import time

import pilepick  # noqa: F401  (MUJOCO_GL)
from pilepick.bench.report import summarise
from pilepick.bench.benchmark import run_benchmark
from pilepick.bench.episode import BenchConfig
from common import run_script  # (beside this script)


def _timed(config: BenchConfig, backend: str) -> tuple[float, list]:
    t0 = time.perf_counter()
    rows = run_benchmark(config, progress=False, backend=backend)
    return time.perf_counter() - t0, rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=40, help="episodes per policy (default 40: 160 in all)")
    parser.add_argument("--robot", default="floating", help="arm or floating (default floating)")
    parser.add_argument("--workers", type=int, default=None, help="workers / actors (default: all cores)")
    parser.add_argument("--ray-first", action="store_true", help="run the ray backend first (order effects)")
    args = parser.parse_args()
    config = BenchConfig(episodes=args.episodes, robot=args.robot, workers=args.workers)
    load = os.getloadavg()
    if args.ray_first:
        ray_s, on_ray = _timed(config, "ray")
        local_s, local = _timed(config, "local")
    else:
        local_s, local = _timed(config, "local")
        ray_s, on_ray = _timed(config, "ray")
    after = os.getloadavg()
    same = all({k: v for k, v in summarise(local, p).__dict__.items() if k != "wall_time_per_episode"}
               == {k: v for k, v in summarise(on_ray, p).__dict__.items() if k != "wall_time_per_episode"}
               for p in config.policies)
    n = len(local)
    print(f"{n} episodes, robot {args.robot}, {config.workers or os.cpu_count()} workers, {os.cpu_count()} cores, "
          f"{'ray' if args.ray_first else 'local'} first")
    print(f"local: {local_s:.1f} s ({n / local_s:.2f} episodes/s)")
    print(f"ray:   {ray_s:.1f} s ({n / ray_s:.2f} episodes/s), Ray start included")
    print(f"ray / local: {ray_s / local_s:.3f} (goal <= 1.10); results equal: {same}")
    print(f"load average (1, 5, 15 min) before: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; "
          f"after: {after[0]:.2f} {after[1]:.2f} {after[2]:.2f}")


if __name__ == "__main__":
    run_script(main)
