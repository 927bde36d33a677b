"""Segmenter speed: inference per image and training step, as ratios to rendering one frame.

    python benchmarks/segment.py                         # shipped weights, fresh sim piles
    python benchmarks/segment.py --weights OUT/best.pt --piles 20 --threads 2

Inference is timed on sim piles of the default benchmark (10 objects, 320x240 top camera):
``predict_perceived`` (the model, mask pasting and the occlusion status), median and 90th
percentile. The training step is the CPU preset's (batch 2, relook) on the same images. The
reference is the time to render one RGB frame of the same scene.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

# torch.optim / torch._dynamo must be loaded before an EGL context exists (machine facts).
import torch
import torch._dynamo  # noqa: F401

import pilepick  # noqa: F401  (MUJOCO_GL)
from pilepick.data.dataset import image_to_tensor, record_to_target
from pilepick.data.scenes import truth_to_record
from pilepick.perception.learned import LearnedPerception, predict_perceived
from pilepick.segment.model import build_model
from pilepick.segment.training import make_sgd, train_step
from pilepick.sim.ground_truth import render_ground_truth
from pilepick.sim.pile import make_pile
from pilepick.sim.render import SceneRenderer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", default=None, help="weights file (default: the shipped relook weights)")
    parser.add_argument("--piles", type=int, default=20, help="piles to time (default 20)")
    parser.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    parser.add_argument("--train-steps", type=int, default=10, help="training steps to time (default 10)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    perception = LearnedPerception(args.weights)
    model = perception.model
    infer, render, detections, samples = [], [], [], []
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
        detections.append(len(perceived.instances))
        record = truth_to_record(render_ground_truth(renderer), "x.png")
        samples.append((image_to_tensor(rgb), record_to_target(record)))
        renderer.close()
    config = model.config
    trainee = build_model(config, seed=0)
    optimizer = make_sgd(trainee)
    steps = []
    for k in range(args.train_steps):
        batch = [samples[(2 * k) % len(samples)], samples[(2 * k + 1) % len(samples)]]
        t0 = time.perf_counter()
        train_step(trainee, optimizer, [b[0] for b in batch], [b[1] for b in batch], lr=1e-3)
        steps.append(time.perf_counter() - t0)
    frame = float(np.median(render))
    rows = [("render one RGB frame (top, 320x240)", frame, None),
            ("inference, median", float(np.median(infer)), f"{np.mean(detections):.1f} detections/img"),
            ("inference, 90th percentile", float(np.percentile(infer, 90)), None),
            (f"training step ({config.variant}, batch 2, untrained)", float(np.median(steps)), None)]
    print(f"{config.variant} {config.backbone} width {config.base_width}, {config.rois_per_image} RoIs/img, "
          f"{args.threads} threads, {args.piles} piles of 10 objects\n")
    print("| what | time (ms) | x render frame | note |\n|---|---|---|---|")
    for name, seconds, note in rows:
        print(f"| {name} | {1000 * seconds:.1f} | {seconds / frame:.0f} | {note or ''} |")


if __name__ == "__main__":
    main()
