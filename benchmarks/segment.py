"""Segmenter speed: inference per image and the training step, as ratios to measured baselines.

    python benchmarks/segment.py                         # shipped weights, fresh sim piles
    python benchmarks/segment.py --weights OUT/best.pt --piles 20 --threads 2

Inference is timed on sim piles of the default benchmark (10 objects, 320x240 top camera):
``predict_perceived`` (the model, mask pasting and the occlusion status), median and 90th
percentile, as a ratio to rendering one RGB frame of the same scene; the model alone as
``predict_image`` calls it (the relook pass and pasting for the kept detections only) against
its full call (every detection's), interleaved; in float32 (the default) and,
where the CPU supports it, in bf16 autocast (``LearnedPerception(precision="bf16")``). The training step is the CPU
preset's (batch 2, relook, untrained) on the same images, in float32 and at the default precision
(bf16 autocast where the CPU supports it), each as a ratio to the forward + backward of the C4
trunk alone on the same batch. Steps are timed interleaved (fp32, default, trunk, ...) so that a
busy machine slows all three alike.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import pilepick  # noqa: F401  (MUJOCO_GL, and the torch-after-GL guard)
import torch
from pilepick.data.dataset import image_to_tensor, record_to_target
from pilepick.data.scenes import truth_to_record
from pilepick.perception.learned import LearnedPerception, predict_perceived
from pilepick.segment.heads import returned_detections
from pilepick.segment.model import build_model, predict_image
from pilepick.segment.precision import default_precision
from pilepick.segment.step import make_sgd, train_step
from pilepick.sim.ground_truth import render_ground_truth
from pilepick.sim.pile import make_pile
from pilepick.sim.render import SceneRenderer
from common import run_script  # (beside this script)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", default=None, help="weights file (default: the shipped relook weights)")
    parser.add_argument("--piles", type=int, default=20, help="piles to time (default 20)")
    parser.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    parser.add_argument("--train-steps", type=int, default=10,
                        help="training steps to time (default 10; 0 times inference only)")
    args = parser.parse_args()
    if args.piles < 1 or args.train_steps < 0:
        parser.error(f"--piles must be >= 1 and --train-steps >= 0, got {args.piles} and {args.train_steps}")
    torch.set_num_threads(args.threads)
    perception = LearnedPerception(args.weights)
    model = perception.model
    precision = default_precision()
    infer, infer_low, render, detections, samples = [], [], [], [], []
    skipping: list[float] = []
    full: list[float] = []
    for seed in range(args.piles):
        pile = make_pile(seed=1000 + seed, num_objects=10)
        renderer = SceneRenderer(pile.scene)
        renderer.rgb("top")  # the first frame also uploads the scene
        t0 = time.perf_counter()
        rgb = renderer.rgb("top")
        render.append(time.perf_counter() - t0)
        predict_perceived(model, rgb, score_threshold=perception.score_threshold)  # warm caches
        t0 = time.perf_counter()
        perceived = predict_perceived(model, rgb, score_threshold=perception.score_threshold)
        infer.append(time.perf_counter() - t0)
        if precision != "fp32":
            t0 = time.perf_counter()
            predict_perceived(model, rgb, score_threshold=perception.score_threshold, precision=precision)
            infer_low.append(time.perf_counter() - t0)
        detections.append(len(perceived.instances))
        for k in range(2):  # which goes first alternates from pile to pile
            if (seed + k) % 2 == 0:
                skipping.append(_timed(predict_image, model, rgb, score_threshold=perception.score_threshold))
            else:
                full.append(_timed(_full_call, model, rgb, perception.score_threshold))
        record = truth_to_record(render_ground_truth(renderer), "x.png")
        samples.append((image_to_tensor(rgb), record_to_target(record)))
        renderer.close()
    config = model.config
    times = _step_times(config, precision, samples, args.train_steps) if args.train_steps else {}
    frame = float(np.median(render))
    res5 = "" if config.res5_channels is None else f", res5 {config.res5_channels} channels"
    print(f"{config.variant} {config.backbone} width {config.base_width}{res5}, {config.rois_per_image} RoIs/img, "
          f"{args.threads} threads, {args.piles} piles of 10 objects\n")
    print("| what | time (ms) | x baseline | baseline |\n|---|---|---|---|")
    print(f"| render one RGB frame (top, 320x240) | {1000 * frame:.1f} | 1 | |")
    print(f"| inference, median ({np.mean(detections):.1f} detections/img) | {1000 * np.median(infer):.1f} | "
          f"{np.median(infer) / frame:.0f} | render |")
    print(f"| inference, 90th percentile | {1000 * np.percentile(infer, 90):.1f} | "
          f"{np.percentile(infer, 90) / frame:.0f} | render |")
    if infer_low:
        print(f"| inference in {precision} (option), median | {1000 * np.median(infer_low):.1f} | "
              f"{np.median(infer_low) / frame:.0f} | render |")
        print(f"| inference in {precision} (option), 90th percentile | {1000 * np.percentile(infer_low, 90):.1f} | "
              f"{np.percentile(infer_low, 90) / frame:.0f} | render |")
    print(f"| the model as `predict_image` calls it (relook for the kept detections), median | "
          f"{1000 * np.median(skipping):.1f} | {np.median(skipping) / frame:.0f} | render |")
    print(f"| the model's full call (relook for every detection), median | {1000 * np.median(full):.1f} | "
          f"{np.median(full) / frame:.0f} | render |")
    if not times:
        return
    trunk_s = float(np.median(times.pop("trunk")))
    print(f"| C4 trunk forward + backward (batch 2) | {1000 * trunk_s:.1f} | 1 | |")
    for name, seconds in times.items():
        print(f"| training step, {name}{' (default)' if name == precision else ''} | "
              f"{1000 * np.median(seconds):.0f} | {np.median(seconds) / trunk_s:.1f} | trunk |")
    if len(times) == 2:
        print(f"\n{precision} step: {np.median(times['fp32']) / np.median(times[precision]):.2f}x faster than fp32")


def _step_times(config, precision: str, samples, steps: int) -> dict[str, list[float]]:
    """Seconds of each of ``steps`` training steps in fp32 and at ``precision``, and of the trunk's
    forward + backward (``"trunk"``), after two warm-up steps each, interleaved."""
    timers = {p: _step_timer(config, p, samples) for p in dict.fromkeys(("fp32", precision))}
    timers["trunk"] = _trunk_timer(config, samples)
    times: dict[str, list[float]] = {name: [] for name in timers}
    for k in range(steps + 2):  # the first two steps warm up
        for name, timer in timers.items():
            seconds = timer(k)
            if k >= 2:
                times[name].append(seconds)
    return times


def _timed(fn, *args, **kwargs) -> float:
    t0 = time.perf_counter()
    fn(*args, **kwargs)
    return time.perf_counter() - t0


@torch.no_grad()
def _full_call(model, rgb: np.ndarray, threshold: float) -> dict[str, torch.Tensor]:
    """What ``predict_image`` did before it passed its thresholds to the model: every detection
    above the model's own floor gets its relook pass and pasting, then they are filtered."""
    (det,) = model([image_to_tensor(rgb)])
    keep = returned_detections(det["scores"], det["labels"], torch.full((model.config.num_classes + 1,), threshold))
    return {key: value[keep] for key, value in det.items()}


def _step_timer(config, precision: str, samples):  # -> Callable[[int], float]
    trainee = build_model(config, seed=0)
    optimizer = make_sgd(trainee)

    def timed(k: int) -> float:
        batch = [samples[(2 * k) % len(samples)], samples[(2 * k + 1) % len(samples)]]
        torch.manual_seed(k)
        t0 = time.perf_counter()
        train_step(trainee, optimizer, [b[0] for b in batch], [b[1] for b in batch], lr=1e-3, precision=precision)
        return time.perf_counter() - t0
    return timed


def _trunk_timer(config, samples):  # -> Callable[[int], float]
    model = build_model(config, seed=0).train()

    def timed(k: int) -> float:
        batch, _ = model.transform([samples[(2 * k) % len(samples)][0], samples[(2 * k + 1) % len(samples)][0]])
        t0 = time.perf_counter()
        model.backbone(batch.tensors).sum().backward()
        return time.perf_counter() - t0
    return timed


if __name__ == "__main__":
    run_script(main)
