"""Benchmark of the physics piles: build-and-settle time, render times, and MuJoCo's raw step rate.

Usage:
    python benchmarks/sim.py [--piles 20] [--seed 0] [--external-only]

Prints a markdown table. Figures are medians over the piles (wall clock, one process). The
reference is MuJoCo's raw ``mj_step`` rate on the same settled 12-object scene: a pile's
settle time divided by its number of physics steps shows the overhead over raw stepping.

External sets: the benchmark writes its own scanned-like set (:mod:`pilepick.assets.demo_set`,
dense meshes whose hulls have 90-630 vertices) to a temporary folder and times 12-object piles of
it (duplicates allowed) with the loader's hull cap and without it, against the default catalog.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import warnings
from collections.abc import Callable

import mujoco
import numpy as np

import pilepick  # noqa: F401  (headless default)
from pilepick.assets import load_catalog, load_external
from pilepick.assets.demo_set import write_demo_set
from pilepick.assets.external import DEFAULT_MAX_HULL_VERTICES
from pilepick.sim.ground_truth import render_ground_truth
from pilepick.sim.pile import Pile, make_pile
from pilepick.sim.render import SceneRenderer

from common import raw_step_time, run_script  # benchmarks/common.py


def median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``fn()`` in seconds (one warm-up call first)."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def pile_rows(catalog, piles: int, seed: int) -> tuple[list[str], Pile]:
    rows, reference = [], None
    for n in (8, 12, 16):
        walls, attempts, steps, occluded = [], [], [], []
        for s in range(seed, seed + piles):
            pile = make_pile(s, n, catalog=catalog)
            walls.append(pile.wall_time)
            attempts.append(pile.attempts)
            steps.append(pile.settle_time / pile.scene.model.opt.timestep)
            with SceneRenderer(pile.scene) as r:
                gt = render_ground_truth(r)
            occluded.append(np.mean([i.occlusion_ratio >= 0.3 for i in gt.instances]))
            if n == 12 and reference is None:
                reference = pile
        ref = reference if n == 12 else pile
        step = raw_step_time(ref.scene.model, ref.scene.data.qpos)
        rows.append(f"| {n} objects | {statistics.median(walls) * 1e3:.0f} ms | "
                    f"{np.mean(attempts):.2f} | {statistics.median(steps):.0f} | "
                    f"{statistics.median(walls) / (statistics.median(steps) * step):.1f}x | "
                    f"{np.mean(occluded):.2f} |")
    return rows, reference


def render_rows(pile: Pile, repeats: int) -> tuple[list[str], float]:
    rows = []
    for width, height in ((320, 240), (640, 480)):
        with SceneRenderer(pile.scene, width, height) as r:
            t = {
                "rgb": median_time(r.rgb, repeats),
                "depth": median_time(r.depth, repeats),
                "segmentation": median_time(r.instance_map, repeats),
                "ground truth": median_time(lambda: render_ground_truth(r), repeats),
            }
        rows.append(f"| {width}x{height} | " + " | ".join(f"{v * 1e3:.1f} ms" for v in t.values()) + " |")
    return rows, t["rgb"]


def external_rows(piles: int, seed: int, num_objects: int = 12) -> list[str]:
    """Median build-and-settle time of piles of a generated external set, against the default catalog."""
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the demo set has objects without collision parts
        folder = write_demo_set(tmp)
        sets = {"default catalog": load_catalog(),
                f"external set, hulls capped at {DEFAULT_MAX_HULL_VERTICES} vertices": load_external(folder),
                "external set, full hulls": load_external(folder, max_hull_vertices=None)}
        medians = {}
        for name, catalog in sets.items():
            walls = [make_pile(s, num_objects, catalog=catalog, allow_duplicates=True).wall_time
                     for s in range(seed, seed + piles)]
            medians[name] = statistics.median(walls)
    base = medians["default catalog"]
    return [f"| {name} | {m * 1e3:.0f} ms | {m / base:.2f}x |" for name, m in medians.items()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--piles", type=int, default=20, help="piles per size (default 20)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--external-only", action="store_true", help="only the external-set table")
    args = parser.parse_args()
    print(f"| {12}-object pile (duplicates allowed) | build + settle (median of {args.piles}) | vs default |")
    print("|---|---|---|")
    print("\n".join(external_rows(args.piles, args.seed)) + "\n")
    if args.external_only:
        return
    catalog = load_catalog()
    rows, reference = pile_rows(catalog, args.piles, args.seed)
    step = raw_step_time(reference.scene.model, reference.scene.data.qpos)
    print(f"MuJoCo {mujoco.__version__}, raw mj_step on the settled 12-object pile, all bodies awake: "
          f"{1 / step:,.0f} steps/s ({step * 1e6:.0f} us/step)\n")
    print("| pile | build + settle (median) | drops per pile | physics steps | wall / raw steps | "
          "objects >= 30 % occluded |")
    print("|---|---|---|---|---|---|")
    print("\n".join(rows))
    render, _ = render_rows(reference, repeats=20)
    print("\n| resolution | RGB | depth | segmentation | full ground truth (12 objects) |")
    print("|---|---|---|---|---|")
    print("\n".join(render))


if __name__ == "__main__":
    run_script(main)
