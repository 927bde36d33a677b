"""Benchmark of the training data: synthesis and sim-scene rates on one core, mask-extraction IoUs.

Usage:
    python benchmarks/data.py [--images 200] [--scenes 20] [--views 6] [--cores 1]

Prints a markdown table. Rates are measured at the training resolution (320x240), pinned to
``--cores`` CPU cores (Linux), writing the full on-disk datasets (PNG images, annotation JSON) to
a temporary folder; the first image or pile is not excluded. Goals: >= 20 synthetic images/s and
>= 5 sim scenes/s on one core. The IoUs are means over the catalog (per object, then over the
objects) of thresholding and of the default foreground CNN (trained on the threshold masks of
all items), against the exact rendered masks.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from common import run_script  # (beside this script)


def pin(cores: int) -> tuple[str, set[int] | None]:
    """Pin this thread, and the threads it starts later, to the first ``cores`` CPUs.

    Returns a description and the previous affinity (None where pinning is not available).
    """
    if not hasattr(os, "sched_setaffinity"):
        return "not pinned (no sched_setaffinity)", None
    previous = os.sched_getaffinity(0)
    chosen = sorted(previous)[:cores]
    os.sched_setaffinity(0, set(chosen))
    return f"pinned to CPU(s) {chosen} of {len(previous)}", previous


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--images", type=int, default=200, help="synthetic images to write (default 200)")
    parser.add_argument("--scenes", type=int, default=20, help="sim piles to write (default 20)")
    parser.add_argument("--views", type=int, default=6, help="instance images per object (default 6)")
    parser.add_argument("--cores", type=int, default=1, help="CPU cores for the rate measurements (default 1)")
    args = parser.parse_args()
    pinned, previous = pin(args.cores)  # before torch, MuJoCo and OpenCV start their threads

    import cv2
    import torch

    import pilepick  # noqa: F401  (headless default)
    from pilepick.assets import load_catalog
    from pilepick.data.foreground import CNNConfig, ThresholdConfig
    from pilepick.data.items import ItemsConfig, evaluate_extraction, render_items
    from pilepick.data.sim_dataset import SimDatasetConfig, build_sim_dataset
    from pilepick.data.synthesis import SynthConfig, Synthesizer, build_synth_dataset

    torch.set_num_threads(args.cores)
    cv2.setNumThreads(args.cores)
    catalog = load_catalog()
    t0 = time.perf_counter()
    items = render_items(catalog, ItemsConfig(views=args.views))
    item_time = time.perf_counter() - t0

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        synth = Synthesizer(items, SynthConfig())
        summary = build_synth_dataset(Path(tmp) / "synth", args.images, items, seed=0, synthesizer=synth,
                                      progress=False)
        synth_rate = args.images / (time.perf_counter() - t0)
        t0 = time.perf_counter()
        for i in range(args.images):
            synth.image(1, i)
        memory_rate = args.images / (time.perf_counter() - t0)
        instances = summary.num_instances / args.images

        sim = build_sim_dataset(Path(tmp) / "sim", SimDatasetConfig(num_scenes=args.scenes), catalog=catalog,
                                progress=False)
        sim_rate = sim.num_scenes / sim.wall_time

    if previous is not None:  # the CNN trains on every core, as it would for a user
        os.sched_setaffinity(0, previous)
        torch.set_num_threads(len(previous))
    report = evaluate_extraction(items, ThresholdConfig(), CNNConfig())

    print(f"pilepick training data, 320x240, {pinned}; {len(catalog)} objects x {args.views} views "
          f"rendered in {item_time:.1f} s\n")
    print("| measure | value | goal |")
    print("|---|---|---|")
    print(f"| synthetic images/s, written to disk ({args.images} images, {instances:.1f} instances each) | "
          f"{synth_rate:.1f} | >= 20 |")
    print(f"| synthetic images/s, in memory | {memory_rate:.1f} | |")
    print(f"| sim scenes/s, written to disk ({sim.num_scenes} piles of 10, RGB + depth + masks) | "
          f"{sim_rate:.1f} | >= 5 |")
    print(f"| mask IoU, thresholding (mean over {len(report.per_object())} objects) | {report.mean_threshold:.3f} | |")
    print(f"| mask IoU, CNN on threshold labels (mean; trained {report.cnn_train_time:.0f} s on "
          f"{torch.get_num_threads()} threads) | {report.mean_cnn:.3f} | |")
    per = sorted(report.per_object().items(), key=lambda kv: kv[1][0])[:5]
    print("\nHardest objects for thresholding (threshold IoU -> CNN IoU): "
          + ", ".join(f"{name} {a:.2f} -> {b:.2f}" for name, (a, b) in per))


if __name__ == "__main__":
    run_script(main)
