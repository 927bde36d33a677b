"""``pilepick eval``: score a trained segmenter on a dataset split (mPQ, mSQ, mDQ, mAP, per class)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("eval", help="score trained segmenter weights on a dataset (mPQ, mSQ, mDQ, mAP)")
    p.add_argument("--weights", type=Path, required=True, help="weights file (OUT/best.pt of pilepick train)")
    p.add_argument("--data", type=Path, required=True, help="dataset folder, split folder or annotations.json")
    p.add_argument("--split", default="test", help="split of a dataset folder with splits (default test)")
    p.add_argument("--variant", choices=("paper", "authors"), default="paper",
                   help="paper: visible-mask matching, SQ over bg/visible/occluded (default); "
                        "authors: the authors' code (amodal matching, SQ over visible/occluded)")
    p.add_argument("--score-threshold", type=float, default=None,
                   help="PQ counts detections with at least this score (default: the one stored with the weights, "
                        "chosen on validation by pilepick train; 0.5 if none). mAP uses every detection")
    p.add_argument("--max-images", type=int, default=None, help="evaluate the first N images (default all)")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: all cores)")
    p.add_argument("--json", action="store_true", help="print the scores as JSON (fractions in [0, 1])")
    p.add_argument("--out", type=Path, default=None, help="also write the JSON scores to this file")
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import os

    import torch

    from pilepick.data.coco import atomic_write_bytes
    from pilepick.data.dataset import PileDataset, split_if_any
    from pilepick.errors import InvalidArgumentError
    from pilepick.segment.evaluation import evaluate_model, stored_score_threshold
    from pilepick.segment.weights import load_weights

    torch.set_num_threads(args.threads or os.cpu_count() or 1)
    if args.max_images is not None and args.max_images < 1:
        raise InvalidArgumentError(f"--max-images {args.max_images} must be >= 1")
    model, config, metadata = load_weights(args.weights)
    threshold = stored_score_threshold(metadata) if args.score_threshold is None else args.score_threshold
    dataset = PileDataset(args.data, split=split_if_any(args.data, args.split))
    count = len(dataset) if args.max_images is None else min(args.max_images, len(dataset))
    result = evaluate_model(model, dataset, score_threshold=threshold, variant=args.variant,
                            indices=range(count), progress=args.progress)
    scores = result.overall.to_dict()
    for c in scores["classes"]:
        c["name"] = dataset.class_names.get(c["class_id"], str(c["class_id"]))
    report = {"weights": str(args.weights), "annotations": str(dataset.path), "score_threshold": threshold,
              "model": config.variant, **scores}
    text = json.dumps(report, indent=1)
    if args.out is not None:
        atomic_write_bytes(args.out, (text + "\n").encode("utf-8"))
    if args.json:
        print(text)
        return 0
    print(result.overall.table(dataset.class_names))
    print(f"\n{config.variant} on {count} images of {dataset.path} ({args.variant} PQ, score >= "
          f"{threshold}): mPQ {scores['mpq']:.3f}  mSQ {scores['msq']:.3f}  mDQ {scores['mdq']:.3f}  "
          f"mAP {scores['map']:.3f}  mSQ visible {scores['msq_visible']:.3f}  "
          f"mSQ occluded {scores['msq_occluded']:.3f}")
    return 0
