"""Where a segmenter loses occluded objects: proposal, classifier or score threshold, by visible fraction.

    python benchmarks/recall_stages.py                      # shipped weights, 60 validation images
    python benchmarks/recall_stages.py --weights OUT/best.pt --data out/weights_data/sim --max-images 200

For every ground-truth object of the split (binned by its true visible fraction, as ``pilepick
eval``'s recall breakdown), three nested stages, each a box test at IoU >= 0.5 against the object's
amodal box:

* *proposal*: some RPN proposal (of the ``rpn_post_nms_test`` the box head sees) covers it;
* *detected*: a detection of its class covers it, at any score the model keeps (>= 0.05);
* *>= threshold*: such a detection scores at least the PQ threshold (default: the weights').

``pilepick eval``'s recall also asks the visible masks to match (IoU >= 0.5), so it is at most the
last column. A drop from *proposal* to *detected* is the box head's classification; from
*detected* to *>= threshold*, low scores.
"""

from __future__ import annotations

import argparse

import numpy as np

import pilepick  # noqa: F401  (MUJOCO_GL, and the torch-after-GL guard)
import torch
from common import add_segmenter_data_options, open_segmenter_data  # benchmarks/common.py
from pilepick.segment.breakdown import VISIBLE_BINS, visible_bin
from torchvision.ops import box_iou

IOU = 0.5


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_segmenter_data_options(parser, max_images=60)
    parser.add_argument("--score-threshold", type=float, default=None,
                        help="the last stage's score (default: the one stored with the weights)")
    args = parser.parse_args()
    perception, dataset, indices = open_segmenter_data(args)
    threshold = perception.score_threshold if args.score_threshold is None else args.score_threshold
    model = perception.model.eval()
    captured: dict[str, object] = {}
    model.rpn.register_forward_hook(lambda module, inputs, output: captured.update(
        proposals=output[0][0], size=inputs[0].image_sizes[0]))
    counts = np.zeros((len(VISIBLE_BINS), 4), int)  # objects, proposal, detected, >= threshold
    for index in indices:
        image, target = dataset[index]
        with torch.no_grad():
            detections = model([image])[0]
        scale = image.shape[-1] / captured["size"][1]  # proposals are in the model's resized frame
        stages = object_stages(target, captured["proposals"] * scale, detections, threshold)
        for bin_index, flags in stages:
            counts[bin_index] += (1, *flags)
    print(f"{len(indices)} images of {dataset.path}, box IoU >= {IOU}, "
          f"score threshold {threshold:g}\n")
    print("| visible fraction | objects | proposal | detected (any score) | >= threshold |\n|---|---|---|---|---|")
    for (label, _, _), (n, *found) in zip(VISIBLE_BINS, counts):
        cells = " | ".join("-" if n == 0 else f"{100.0 * f / n:.0f} %" for f in found)
        print(f"| {label} | {n} | {cells} |")


def object_stages(target: dict, proposals: torch.Tensor, detections: dict, threshold: float
                  ) -> list[tuple[int, tuple[bool, bool, bool]]]:
    """Per ground-truth object of ``target``: its visible-fraction bin and whether it passed each stage."""
    visible = target["visible_masks"].flatten(1).sum(1).float()
    amodal = (target["visible_masks"] | target["occluded_masks"]).flatten(1).sum(1).float()
    fractions = (visible / amodal.clamp(min=1)).tolist()
    boxes = target["boxes"]
    best_proposal = box_iou(boxes, proposals).max(1).values if len(proposals) else torch.zeros(len(boxes))
    out = []
    for k, fraction in enumerate(fractions):
        same = detections["labels"] == target["labels"][k]
        covers = box_iou(boxes[k:k + 1], detections["boxes"][same])[0] >= IOU
        scored = covers & (detections["scores"][same] >= threshold)
        out.append((visible_bin(fraction), (bool(best_proposal[k] >= IOU), bool(covers.any()), bool(scored.any()))))
    return out


if __name__ == "__main__":
    main()
