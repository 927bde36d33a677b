"""``pilepick train``: train a segmenter (softmax, softmax_x2 or relook) on annotated or synthetic piles."""

from __future__ import annotations

import argparse
from pathlib import Path

from pilepick.cli.objects import add_objects_option, check_data_classes, load_objects_arg


def register(sub: argparse._SubParsersAction) -> None:
    from pilepick.segment.config import BACKBONES, INPUTS, VARIANTS

    p = sub.add_parser("train", help="train the relook (or softmax) segmenter; writes OUT/best.pt")
    p.add_argument("--model", choices=VARIANTS, default="relook", help="model variant (default relook)")
    p.add_argument("--input", choices=INPUTS, default="rgb",
                   help="model input: rgb (default, the paper's) or rgbd (RGB + the depth images of a sim dataset, "
                        "metres; needs --data with depth, not --synthetic; --init may be RGB weights)")
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--data", type=Path, nargs="+", metavar="DATA",
                        help="dataset folder with a train split (pilepick dataset sim), or an annotations.json / "
                             "image folder (pilepick dataset synth); several are trained on as one (same classes)")
    source.add_argument("--synthetic", action="store_true",
                        help="synthesise piles on the fly from instance images (the paper's 2D synthesis)")
    p.add_argument("--items", type=Path, default=None,
                   help="with --synthetic: item folder (default: render the items of --objects)")
    p.add_argument("--authors-augmentation", action="store_true",
                   help="with --synthetic: the authors' code's synthesis (as pilepick dataset synth "
                        "--authors-augmentation)")
    add_objects_option(p, duplicates=False, help=(
        "the object set the model is for (an external set or a generated catalog): its classes size the "
        "class-specific layers (default: the data's classes); with --init, weights for other classes are "
        "fine-tuned with those layers resized; with --synthetic and no --items its items are rendered"))
    p.add_argument("--val", type=Path, default=None,
                   help="validation data (default: the val split of the first --data; none for --synthetic)")
    p.add_argument("--out", type=Path, required=True, help="output folder (best.pt, last.pt, checkpoint.pt, ...)")
    p.add_argument("--iters", type=int, default=5000, help="training iterations (default 5000: under 2 h on 2 cores)")
    p.add_argument("--batch-size", type=int, default=2, help="images per iteration (default 2)")
    p.add_argument("--lr", type=float, default=0.02, help="peak learning rate (default 0.02)")
    p.add_argument("--warmup", type=int, default=100, help="linear warm-up iterations (default 100)")
    p.add_argument("--seed", type=int, default=0, help="seed of weights, data order and sampling (default 0)")
    p.add_argument("--val-every", type=int, default=500, help="validate every N iterations (default 500)")
    p.add_argument("--val-images", type=int, default=None, help="validate on the first N images (default all)")
    p.add_argument("--checkpoint-every", type=int, default=100, help="checkpoint every N iterations (default 100)")
    p.add_argument("--preset", choices=("cpu", "paper"), default="cpu",
                   help="model size: cpu (ResNet-18 C4, 320x240; default) or paper (ResNet-50 C4, 600 px)")
    p.add_argument("--backbone", choices=BACKBONES, default=None, help="override the preset's backbone")
    p.add_argument("--base-width", type=int, default=None,
                   help="override the preset's conv1 width (CPU 32); --init weights an integer factor narrower start "
                        "the wider model computing their function")
    p.add_argument("--res5-channels", type=int, default=None, metavar="C",
                   help="override res5's output channels (default: the trunk's width, 256 for the CPU preset); "
                        "--init weights an integer factor narrower start the wider model computing their function")
    p.add_argument("--rois-per-image", type=int, default=None,
                   help="override the preset's RoIs an image the box head trains on (CPU 64); weights trained with "
                        "another count may start the run (--init)")
    p.add_argument("--roi-positive-fraction", type=float, default=None, metavar="F",
                   help="override the preset's largest share of those RoIs matched to an object (0.25); weights "
                        "trained with another share may start the run (--init)")
    p.add_argument("--min-size", type=int, default=None,
                   help="override the preset's input scale: images are resized so the short side is this (CPU 240)")
    p.add_argument("--max-size", type=int, default=None, help="override the preset's longest input side (CPU 320)")
    p.add_argument("--anchor-sizes", type=_sizes, default=None, metavar="S,S,...",
                   help="override the preset's anchor side lengths in input pixels (CPU 16,32,64,128); scale them "
                        "with --min-size. Weights of another scale with as many sizes may start the run (--init)")
    p.add_argument("--mask-class-weights", type=_three_weights, default=None, metavar="BG,VIS,OCC",
                   help="weights of background, visible and occluded pixels in the 3-class mask loss "
                        "(default 1,1,1; e.g. 1,1,2 to weigh the rare occluded pixels double)")
    p.add_argument("--roi-occlusion-power", type=float, default=None, metavar="P",
                   help="give occluded objects more of the positive RoIs: each object's share is proportional to "
                        "its visible fraction to the power -P (0: every object alike; default: torchvision's "
                        "uniform draw over the matching proposals)")
    p.add_argument("--color-jitter", type=float, default=0.0, metavar="S",
                   help="change each training image's brightness, contrast and saturation by random factors in "
                        "[1/(1+S), 1+S] (seeded; the hue is kept); default 0: none")
    p.add_argument("--min-visible-pixels", type=int, default=0, metavar="N",
                   help="train on the objects with at least N visible pixels; default 0: every object, "
                        "1: not the wholly hidden ones")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: all cores)")
    p.add_argument("--device", default="cpu", help="torch device: cpu (default) or cuda")
    p.add_argument("--precision", choices=("bf16", "fp32"), default=None,
                   help="arithmetic of the forward pass: bf16 autocast (the default where the CPU or GPU "
                        "supports bfloat16: about 2x faster per step) or fp32; weights stay fp32")
    p.add_argument("--init", type=Path, default=None,
                   help="start from these weights (same model settings) instead of a seeded initialisation: "
                        "fine-tune on new data or new classes (see --objects), or train a finished model further; "
                        "RGB weights also start an --input rgbd model (conv1's depth weights start at zero)")
    p.add_argument("--init-trunk", type=Path, default=None, metavar="W",
                   help="start conv1 .. res5 from the weights W (any variant and classes, same trunk settings; "
                        "e.g. assets/weights/trunk.pt), the RPN and heads from the seeded initialisation; "
                        "not with --init")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    p.add_argument("--overwrite", action="store_true", help="start again in an --out that holds a run")
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import torch

    from pilepick.core.errors import InvalidArgumentError
    from pilepick.core.limits import available_cores
    from pilepick.segment.config import SegmenterConfig
    from pilepick.segment.trainer import TrainConfig, train
    from pilepick.segment.step import SGDConfig

    if args.items is not None and not args.synthetic:
        raise InvalidArgumentError("--items is only used with --synthetic")
    if args.authors_augmentation and not args.synthetic:
        raise InvalidArgumentError("--authors-augmentation is only used with --synthetic")
    if args.input == "rgbd" and args.synthetic:
        raise InvalidArgumentError("--input rgbd needs depth images, and --synthetic (2D synthesis) has none; "
                                   "train on a sim dataset with depth (--data DIR of `pilepick dataset sim`)")
    torch.set_num_threads(args.threads or available_cores())  # at most the cores (pilepick.cli.check_bounds)
    catalog = None if args.objects is None else load_objects_arg(args)
    source, val = _sources(args, catalog)
    overrides = {k: v for k, v in (("backbone", args.backbone), ("base_width", args.base_width),
                                   ("res5_channels", args.res5_channels),
                                   ("rois_per_image", args.rois_per_image),
                                   ("roi_positive_fraction", args.roi_positive_fraction), ("min_size", args.min_size),
                                   ("max_size", args.max_size), ("anchor_sizes", args.anchor_sizes),
                                   ("mask_class_weights", args.mask_class_weights),
                                   ("roi_occlusion_power", args.roi_occlusion_power)) if v is not None}
    num_classes = max(c.id for c in source.categories) if catalog is None else _num_classes(catalog, source)
    preset = SegmenterConfig.cpu if args.preset == "cpu" else SegmenterConfig.paper
    model_config = preset(num_classes, variant=args.model, input=args.input, **overrides)
    config = TrainConfig(iters=args.iters, batch_size=args.batch_size, seed=args.seed,
                         sgd=SGDConfig(lr=args.lr, warmup_iters=args.warmup), val_every=args.val_every,
                         val_images=args.val_images, checkpoint_every=args.checkpoint_every,
                         precision=args.precision, color_jitter=args.color_jitter,
                         min_visible_pixels=args.min_visible_pixels)
    result = train(args.out, model_config, config, source, val, init=args.init, init_trunk=args.init_trunk,
                   resume=args.resume, overwrite=args.overwrite, progress=args.progress, device=args.device)
    best = "" if result.best_val is None else (
        f" (val mPQ {result.best_val['mpq']:.3f}, mAP {result.best_val['map']:.3f})")
    print(f"trained {result.iterations} iterations in {result.wall_time / 60:.1f} min; "
          f"best: {result.best_path} at iteration {result.best_iteration}{best}; last: {result.last_path}")
    return 0


def _three_weights(text: str) -> tuple[float, float, float]:
    """``"1,1,2"`` -> ``(1.0, 1.0, 2.0)`` (argparse type; the config checks the values)."""
    parts = text.split(",")
    try:
        weights = tuple(float(p) for p in parts)
    except ValueError:
        weights = ()
    if len(weights) != 3:
        raise argparse.ArgumentTypeError(f"expected 3 comma-separated numbers BG,VIS,OCC, got {text!r}")
    return weights  # type: ignore[return-value]


def _sizes(text: str) -> tuple[int, ...]:
    """``"32,64,128,256"`` -> ``(32, 64, 128, 256)`` (argparse type; the config checks the values)."""
    try:
        sizes = tuple(int(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated whole pixel sizes, got {text!r}") from None
    return sizes


def _num_classes(catalog, source) -> int:  # (Catalog, TrainSource) -> int
    """The set's largest class id, after checking that the data's classes are the set's."""
    check_data_classes(catalog, {c.id: c.name for c in source.categories}, "the training data")
    return max(m.class_id for m in catalog)


def _sources(args: argparse.Namespace, catalog=None):  # -> (TrainSource, PileDataset | None)
    from pilepick.data.dataset import PileDataset, split_if_any
    from pilepick.segment.sources import DatasetSource

    depth = args.input == "rgbd"
    val = None if args.val is None else PileDataset(args.val, split=split_if_any(args.val, "val"), with_depth=depth)
    if args.data is not None:
        source = DatasetSource([PileDataset(d, split=split_if_any(d, "train"), with_depth=depth) for d in args.data],
                               args.seed)
        first = args.data[0]
        if val is None and (first / "val" / "annotations.json").is_file():
            val = PileDataset(first, split="val", with_depth=depth)
        return source, val
    from pilepick.data.dataset import SyntheticPileDataset
    from pilepick.data.items import read_items, render_items
    from pilepick.data.synthesis import SynthConfig, Synthesizer

    if args.items is not None:
        items = read_items(args.items)
    else:
        from pilepick.assets import load_objects

        items = render_items(load_objects(catalog), progress=args.progress)
    config = SynthConfig.authors_code() if args.authors_augmentation else None
    return SyntheticPileDataset(Synthesizer(items, config), seed=args.seed), val
