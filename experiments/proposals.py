"""Test-time RPN proposals against speed and accuracy: one table row per proposal count.

    python experiments/proposals.py                                  # shipped weights, 100 validation images
    python experiments/proposals.py --counts 100,200 --max-images 200 --split test

For each count (``set_test_proposals``; ``LearnedPerception(proposals=N)``, ``pilepick eval
--proposals N``) the same images are predicted and scored: the model's median time an image
(forward, mask pasting; no occlusion status; the counts are timed interleaved, image by image),
paper-variant mPQ and mAP at the weights' stored score threshold, and ``pilepick eval``'s recall by
visible fraction.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import pilepick  # noqa: F401  (MUJOCO_GL, and the torch-after-GL guard)
from pilepick.segment.breakdown import VISIBLE_BINS, detection_breakdown
from pilepick.segment.evaluation import predict_dataset, score_predictions
from pilepick.segment.factory import set_test_proposals

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from common import add_segmenter_data_options, open_segmenter_data  # noqa: E402  (benchmarks/common.py)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_segmenter_data_options(parser, max_images=100)
    parser.add_argument("--counts", default="30,50,100,200,300", help="proposal counts (default 30,50,100,200,300)")
    args = parser.parse_args()
    counts = [int(c) for c in args.counts.split(",")]
    perception, dataset, indices = open_segmenter_data(args)
    model, threshold = perception.model, perception.score_threshold
    stored = model.config.rpn_post_nms_test
    images: dict[int, list] = {count: [] for count in counts}
    seconds: dict[int, list[float]] = {count: [] for count in counts}
    predict_dataset(model, dataset, indices[:1])  # warm caches
    for index in indices:  # the counts interleaved, so that a busy machine slows all alike
        for count in counts:
            set_test_proposals(model, count)
            t0 = time.perf_counter()
            images[count] += predict_dataset(model, dataset, [index])
            seconds[count].append(time.perf_counter() - t0)
    print(f"{len(indices)} images of {dataset.path}, {args.threads} threads, score threshold {threshold:g}, "
          f"stored proposals {stored}\n")
    bins = " | ".join(f"recall {label}" for label, _, _ in VISIBLE_BINS)
    print(f"| proposals | ms / image (median) | mPQ | mAP | {bins} |\n|---|---|---|---|{'---|' * len(VISIBLE_BINS)}")
    for count in counts:
        scores = score_predictions(images[count], threshold).overall
        kept = [(im.gt, [p for p in im.pred if p.score >= threshold]) for im in images[count]]
        recall = " | ".join("-" if b.recall is None else f"{100 * b.recall:.1f} %"
                            for b in detection_breakdown(kept).recall_by_visible)
        print(f"| {count}{' (stored)' if count == stored else ''} | {1000 * float(np.median(seconds[count])):.0f} | "
              f"{scores.mpq:.3f} | {scores.map:.3f} | {recall} |")


if __name__ == "__main__":
    main()
