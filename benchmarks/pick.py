"""Benchmark of the pick primitive: wall time per pick, success rate, IK solve time, sim steps per pick.

Usage:
    python benchmarks/pick.py [--piles 20] [--num-objects 12]

For each robot (the arm, the floating cup) it picks the top-most object of seeded piles into the
obstacle bin, and prints a markdown table. The floor is MuJoCo's raw step rate: a pick's physics
steps times the raw step time of the same scene is the least a pick could cost.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import pilepick  # noqa: F401  (headless default)
from pilepick.assets.robot import ArmConfig, FloatingCupConfig
from pilepick.policies.pixels import highest_mask, pick_pixel
from pilepick.robot.ik import ArmIK
from pilepick.robot.pick import pick
from pilepick.robot.robots import DOWN, make_robot
from pilepick.sim.ground_truth import render_ground_truth
from pilepick.sim.pile import make_pile
from pilepick.sim.render import SceneRenderer

from common import raw_step_time  # benchmarks/common.py


def ik_solve_time(repeats: int = 200) -> float:
    """Seconds per mink QP solve (one differential IK step) on the arm-only model."""
    ik = ArmIK()
    rng = np.random.default_rng(0)
    targets = np.column_stack([rng.uniform(0.35, 0.7, repeats), rng.uniform(-0.3, 0.3, repeats),
                               rng.uniform(0.1, 0.4, repeats)])
    ik.reset(np.array(ik.config.home))
    t0 = time.perf_counter()
    for target in targets:
        ik.step(target, DOWN, 0.02)
    return (time.perf_counter() - t0) / repeats


def bench_robot(name: str, config, piles: int, num_objects: int) -> str:
    walls, steps, ratios, successes = [], [], [], 0
    for seed in range(piles):
        pile = make_pile(seed, num_objects, robot=config)
        robot = make_robot(pile.scene)
        with SceneRenderer(pile.scene) as renderer:
            gt = render_ground_truth(renderer)
        top = highest_mask(gt.visible_masks, gt.depth, min_pixels=50)
        step = raw_step_time(pile.scene.model, pile.scene.data.qpos)
        result = pick(robot, pick_pixel(gt.instances[top].visible, gt.depth), gt.depth, gt.camera)
        successes += result.success
        walls.append(result.wall_time)
        steps.append(result.physics_steps)
        ratios.append(result.wall_time / (result.physics_steps * step))
    return (f"| {name} | {statistics.median(walls) * 1e3:.0f} ms | {successes}/{piles} | "
            f"{statistics.median(steps):.0f} | {statistics.median(ratios):.2f}x |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--piles", type=int, default=20)
    parser.add_argument("--num-objects", type=int, default=12)
    args = parser.parse_args()
    print(f"mink IK: {ik_solve_time() * 1e3:.2f} ms per QP solve (daqp)\n")
    print("| robot | wall time per pick (median) | single-pick success | physics steps per pick | "
          "wall / (steps x raw awake step) |")
    print("|---|---|---|---|---|")
    print(bench_robot("arm (mink IK)", ArmConfig(), args.piles, args.num_objects))
    print(bench_robot("floating cup", FloatingCupConfig(), args.piles, args.num_objects))


if __name__ == "__main__":
    main()
