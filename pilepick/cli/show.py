"""``pilepick show``: draw one example of a dataset (visible filled, occluded hatched) to a PNG."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("show", help="draw one image of a dataset with its visible and occluded masks")
    p.add_argument("path", type=Path, help="dataset folder, split folder or annotations.json")
    p.add_argument("--split", default=None, help="split of a dataset folder (train, val, test)")
    p.add_argument("--index", type=int, default=0, help="image position in the annotation file (default 0)")
    p.add_argument("--out", type=Path, required=True, help="output PNG")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pilepick.core.io import write_rgb
    from pilepick.data.dataset import PileDataset
    from pilepick.data.visualize import draw_overlay
    from pilepick.core.errors import InvalidArgumentError

    dataset = PileDataset(args.path, split=args.split)
    if not -len(dataset) <= args.index < len(dataset):
        raise InvalidArgumentError(f"--index {args.index} is out of range: {dataset.path} has {len(dataset)} images")
    record = dataset.record(args.index)
    names = dataset.class_names
    labels = [names.get(inst.category_id, str(inst.category_id)) for inst in record.instances]
    shape = (len(labels), record.height, record.width)
    visible = [inst.visible for inst in record.instances]
    occluded = [inst.occluded for inst in record.instances]
    import numpy as np

    overlay = draw_overlay(dataset.rgb(args.index), np.stack(visible) if visible else np.zeros(shape, bool),
                           np.stack(occluded) if occluded else np.zeros(shape, bool), labels)
    write_rgb(args.out, overlay)
    print(f"{record.file_name} (image id {record.id}): {len(labels)} instances; wrote {args.out}")
    return 0
