"""Benchmark of the pick primitive: wall time per pick, success rate, IK solve time, sim steps per pick.

Usage:
    python benchmarks/pick.py [--piles 20] [--num-objects 12] [--mass-piles 6] [--limits-only]

For each robot (the arm, the floating cup) it picks the top-most object of seeded piles into the
obstacle bin, and prints a markdown table. The floor is MuJoCo's raw step rate: a pick's physics
steps times the raw step time of the same scene is the least a pick could cost.

Suction limits: with the arm, it picks the top-most object of piles of a generated external set
(:mod:`pilepick.assets.demo_set`, written to a temporary folder) whose objects all get one mass,
for several masses, and prints the single-pick success by mass and by the object's largest extent.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import warnings
from dataclasses import replace

import numpy as np

import pilepick  # noqa: F401  (headless default)
from pilepick.assets import Catalog, load_external
from pilepick.assets.demo_set import write_demo_set
from pilepick.assets.robot import ArmConfig, FloatingCupConfig
from pilepick.policies.pixels import highest_mask, pick_pixel
from pilepick.robot.ik import ArmIK
from pilepick.robot.pick import pick
from pilepick.robot.robots import DOWN, make_robot
from pilepick.sim.ground_truth import render_ground_truth
from pilepick.sim.pile import make_pile
from pilepick.sim.render import SceneRenderer

from common import raw_step_time, run_script  # benchmarks/common.py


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


MASSES = (0.1, 0.3, 0.6, 0.9, 1.2, 1.8)  # kg
SIZE_EDGES = (0.06, 0.10, 0.15)  # m, largest extent


def _with_mass(catalog: Catalog, mass: float) -> Catalog:
    """The catalog with every object's mass set to ``mass`` kg (inertia scaled with it)."""
    return Catalog([replace(o, mass=mass, inertia=tuple(i * mass / o.mass for i in o.inertia)) for o in catalog],
                   catalog.root)


def pick_top(pile) -> tuple[object, str | None]:  # (ObjectModel, failure)
    """Pick the pile's top-most object into the obstacle bin: (its model, the failure or None)."""
    robot = make_robot(pile.scene)
    with SceneRenderer(pile.scene) as renderer:
        gt = render_ground_truth(renderer)
    top = highest_mask(gt.visible_masks, gt.depth, min_pixels=50)
    result = pick(robot, pick_pixel(gt.instances[top].visible, gt.depth), gt.depth, gt.camera)
    return pile.scene.instances[gt.instances[top].index].model, (None if result.success else str(result.failure))


def limit_rows(piles: int, num_objects: int) -> tuple[list[str], list[str]]:
    """Success by mass and by size of the top-most object, arm, generated external set."""
    records = []  # (mass, size, failure)
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        base = load_external(write_demo_set(tmp))
        for mass in MASSES:
            catalog = _with_mass(base, mass)
            for seed in range(piles):
                pile = make_pile(seed, num_objects, catalog=catalog, allow_duplicates=True, robot=ArmConfig())
                model, failure = pick_top(pile)
                records.append((mass, max(model.size), failure))
    by_mass = []
    for mass in MASSES:
        rows = [r for r in records if r[0] == mass]
        fails = sorted({r[2] for r in rows if r[2]})
        by_mass.append(f"| {mass:.1f} kg | {sum(r[2] is None for r in rows)}/{len(rows)} | {', '.join(fails) or '-'} |")
    by_size = []
    edges = (0.0, *SIZE_EDGES, float("inf"))
    for lo, hi in zip(edges[:-1], edges[1:]):
        for light in (True, False):
            rows = [r for r in records if lo <= r[1] < hi and (r[0] <= 0.6) == light]
            if rows:
                span = f"{lo * 100:.0f}-{hi * 100:.0f} cm" if hi < float("inf") else f">= {lo * 100:.0f} cm"
                by_size.append(f"| {span} | {'<= 0.6' if light else '> 0.6'} kg | "
                               f"{sum(r[2] is None for r in rows)}/{len(rows)} |")
    return by_mass, by_size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--piles", type=int, default=20)
    parser.add_argument("--num-objects", type=int, default=12)
    parser.add_argument("--mass-piles", type=int, default=6, help="piles per mass in the suction-limit tables")
    parser.add_argument("--limits-only", action="store_true", help="only the suction-limit tables")
    args = parser.parse_args()
    by_mass, by_size = limit_rows(args.mass_piles, args.num_objects)
    print("| object mass (all objects of the pile) | arm single-pick success | failures |\n|---|---|---|")
    print("\n".join(by_mass))
    print("\n| largest extent | mass | arm single-pick success |\n|---|---|---|")
    print("\n".join(by_size) + "\n")
    if args.limits_only:
        return
    print(f"mink IK: {ik_solve_time() * 1e3:.2f} ms per QP solve (daqp)\n")
    print("| robot | wall time per pick (median) | single-pick success | physics steps per pick | "
          "wall / (steps x raw awake step) |")
    print("|---|---|---|---|---|")
    print(bench_robot("arm (mink IK)", ArmConfig(), args.piles, args.num_objects))
    print(bench_robot("floating cup", FloatingCupConfig(), args.piles, args.num_objects))


if __name__ == "__main__":
    run_script(main)
