"""Training step of this checkout against an older one, on the same images, in alternating processes.

    git worktree add /tmp/pilepick-before 6f1724a      # the code before issue 11's speed work
    python experiments/step_against.py /tmp/pilepick-before --rounds 5

The CPU preset's step (relook, batch 2, untrained, seed 0) is timed on 6 sim piles of 10 objects
(seeds 1000-1005, rendered once by this checkout and saved). Each round starts a fresh process of
the older checkout (its ``train_step`` at ``--before-precision``, default fp32: all it had) and
then one of this checkout (``--precision``, default: what the CPU supports), ``--steps`` timed
steps each after two warm-up steps. Alternating processes lets a busy machine slow both alike;
the table gives min and median over all rounds and the ratios. The older checkout must have
``build_model``, ``SegmenterConfig.cpu``, ``make_sgd`` and ``train_step`` (every version since the
segmenter's first).
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", type=Path, help="root of the older checkout (holding its pilepick/)")
    parser.add_argument("--rounds", type=int, default=5, help="alternations (default 5)")
    parser.add_argument("--steps", type=int, default=12, help="timed steps per process (default 12)")
    parser.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    parser.add_argument("--precision", default=None, help="this checkout's precision (default: the CPU's default)")
    parser.add_argument("--before-precision", default="fp32", help="the older checkout's (default fp32)")
    parser.add_argument("--worker", nargs=2, metavar=("SAMPLES", "PRECISION"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        _worker(Path(args.worker[0]), args.worker[1], args.steps, args.threads)
        return
    if not (args.before / "pilepick" / "__init__.py").is_file():
        parser.error(f"{str(args.before)!r} holds no pilepick/ package")
    precision = args.precision or _default_precision()
    with tempfile.TemporaryDirectory() as tmp:
        samples = Path(tmp) / "samples.pt"
        _save_samples(samples)
        runs = {"before": (args.before, args.before_precision), "now": (HERE, precision)}
        times: dict[str, list[float]] = {name: [] for name in runs}
        for _ in range(args.rounds):
            for name, (root, p) in runs.items():
                times[name] += _run_worker(root, samples, p, args.steps, args.threads)
    print(f"training step, CPU preset, batch 2, {args.threads} threads, {args.rounds} rounds x {args.steps} steps\n")
    print("| code | precision | min (ms) | median (ms) |\n|---|---|---|---|")
    for name, (root, p) in runs.items():
        print(f"| {name} ({root}) | {p} | {1000 * min(times[name]):.0f} | {1000 * np.median(times[name]):.0f} |")
    print(f"\nspeed-up: {min(times['before']) / min(times['now']):.2f}x (min), "
          f"{np.median(times['before']) / np.median(times['now']):.2f}x (median)")


def _default_precision() -> str:
    # pilepick is imported inside functions: a worker must import the checkout on its PYTHONPATH
    from pilepick.segment.precision import default_precision

    return default_precision()


def _save_samples(path: Path) -> None:
    import pilepick  # noqa: F401  (MUJOCO_GL)
    import torch
    from pilepick.data.dataset import image_to_tensor, record_to_target
    from pilepick.data.scenes import truth_to_record
    from pilepick.sim.ground_truth import render_ground_truth
    from pilepick.sim.pile import make_pile
    from pilepick.sim.render import SceneRenderer

    samples = []
    for seed in range(1000, 1006):
        renderer = SceneRenderer(make_pile(seed=seed, num_objects=10).scene)
        rgb = renderer.rgb("top")
        samples.append((image_to_tensor(rgb), record_to_target(truth_to_record(render_ground_truth(renderer), "x.png"))))
        renderer.close()
    torch.save(samples, path)


def _run_worker(root: Path, samples: Path, precision: str, steps: int, threads: int) -> list[float]:
    env = {**os.environ, "PYTHONPATH": str(root)}
    cmd = [sys.executable, __file__, str(root), "--worker", str(samples), precision, "--steps", str(steps),
           "--threads", str(threads)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"the step worker of {root} failed:\n{out.stderr[-2000:]}")
    result = json.loads(out.stdout.strip().splitlines()[-1])
    if Path(result["package"]).resolve() != (root / "pilepick").resolve():
        raise SystemExit(f"the worker imported pilepick from {result['package']}, not from {root}")
    return result["times"]


def _worker(samples_file: Path, precision: str, steps: int, threads: int) -> None:
    import pilepick
    import torch
    from pilepick.segment.config import SegmenterConfig
    from pilepick.segment.model import build_model
    from pilepick.segment.step import make_sgd, train_step

    torch.set_num_threads(threads)
    samples = torch.load(samples_file, weights_only=False)
    model = build_model(SegmenterConfig.cpu(40), seed=0)
    optimizer = make_sgd(model)
    options = {"precision": precision} if "precision" in inspect.signature(train_step).parameters else {}
    if not options and precision != "fp32":
        raise SystemExit(f"this checkout's train_step has no precision, so it cannot run {precision!r}")
    times = []
    for k in range(steps + 2):  # two warm-up steps
        batch = [samples[(2 * k) % len(samples)], samples[(2 * k + 1) % len(samples)]]
        torch.manual_seed(k)
        t0 = time.perf_counter()
        train_step(model, optimizer, [b[0] for b in batch], [b[1] for b in batch], lr=1e-3, **options)
        if k >= 2:
            times.append(time.perf_counter() - t0)
    print(json.dumps({"package": str(Path(pilepick.__file__).parent), "times": times}))


if __name__ == "__main__":
    main()
