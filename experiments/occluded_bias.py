"""Test-time occluded-logit bias against the occluded masks and PQ: one table row per bias.

    python experiments/occluded_bias.py                                  # shipped weights, 100 validation images
    python experiments/occluded_bias.py --biases 0,0.5 --max-images 200 --split test

For each bias (``set_occluded_bias``; ``LearnedPerception(occluded_bias=B)``, ``pilepick eval
--occluded-bias B``) the same images are predicted and scored at the weights' stored score
threshold: paper-variant mPQ, mSQ of the occluded and visible masks, and ``pilepick eval``'s
predicted / true occluded area (median over the matched instances with a true occluded area) and the
share of those predicted with no occluded pixel. The bias moves no box, class or score, so mAP and
recall are those of bias 0 and are not repeated.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pilepick  # noqa: F401  (MUJOCO_GL, and the torch-after-GL guard)
from pilepick.segment.breakdown import detection_breakdown
from pilepick.segment.evaluation import predict_dataset, score_predictions
from pilepick.segment.factory import set_occluded_bias

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from common import add_segmenter_data_options, open_segmenter_data  # noqa: E402  (benchmarks/common.py)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_segmenter_data_options(parser, max_images=100)
    parser.add_argument("--biases", default="0,0.25,0.5,1", help="biases to add to the occluded logit "
                        "(default 0,0.25,0.5,1)")
    args = parser.parse_args()
    biases = [float(b) for b in args.biases.split(",")]
    perception, dataset, indices = open_segmenter_data(args)
    model, threshold = perception.model, perception.score_threshold
    images: dict[float, list] = {}
    for bias in biases:
        set_occluded_bias(model, bias)
        images[bias] = predict_dataset(model, dataset, indices)
    print(f"{len(indices)} images of {dataset.path}, score threshold {threshold:g}\n")
    print("| occluded bias | mPQ | mSQ occluded | mSQ visible | occluded area pred / true, median | "
          "empty occluded masks |\n|---|---|---|---|---|---|")
    for bias in biases:
        scores = score_predictions(images[bias], threshold, compute_ap=False).overall
        kept = [(im.gt, [p for p in im.pred if p.score >= threshold]) for im in images[bias]]
        breakdown = detection_breakdown(kept)
        ratio = "-" if breakdown.occluded_ratio_median is None else f"{breakdown.occluded_ratio_median:.2f}"
        empty = "-" if breakdown.occluded_empty_fraction is None else f"{100 * breakdown.occluded_empty_fraction:.1f} %"
        print(f"| {bias:g} | {scores.mpq:.3f} | {scores.msq_occluded:.3f} | {scores.msq_visible:.3f} | "
              f"{ratio} | {empty} |")


if __name__ == "__main__":
    main()
