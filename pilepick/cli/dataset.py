"""``pilepick dataset``: build training data (sim piles, instance images, masks, synthetic piles).

Subcommands:
    sim     rendered piles with exact visible/occluded masks, split train/val/test by pile.
    items   instance images of every object on black (or, with --from-photos, a user's photos).
    masks   foreground masks for a folder of images on a dark background.
    synth   synthetic piles stacked from instance images onto the empty bin.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pilepick.cli.objects import (OBJECTS_HELP, add_mesh_options, add_objects_option, class_names,
                                  load_objects_arg)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("dataset", help="build training data: sim piles, instance images, masks, synthetic piles")
    inner = p.add_subparsers(dest="dataset_command", required=True)
    _register_sim(inner)
    _register_items(inner)
    _register_masks(inner)
    _register_synth(inner)


def _progress(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")


def _classes(p: argparse.ArgumentParser) -> None:
    p.add_argument("--classes", type=str, default=None,
                   help="comma-separated object names: use only these objects of the set (default: all)")


def _catalog(args: argparse.Namespace):  # -> Catalog
    catalog = load_objects_arg(args)
    if args.classes is None:
        return catalog
    return catalog.subset(class_names(args.classes))


def _cnn_iterations(p: argparse.ArgumentParser) -> None:
    # The default stays CNNConfig's, read when the command runs: importing pilepick.data.foreground
    # here would import torch for every command's parser (seconds before any check could run).
    p.add_argument("--cnn-iterations", type=int, default=None,
                   help="training steps of the foreground CNN (default: those of pilepick.data.foreground.CNNConfig)")


def _cnn_config(args: argparse.Namespace):  # -> CNNConfig
    """The foreground CNN's settings: ``--cnn-iterations`` (if given) and ``--seed``."""
    from pilepick.data.foreground import CNNConfig

    iterations = {} if args.cnn_iterations is None else {"iterations": args.cnn_iterations}
    return CNNConfig(seed=args.seed, **iterations)


def _register_sim(inner: argparse._SubParsersAction) -> None:
    p = inner.add_parser("sim", help="rendered piles with exact visible and occluded masks")
    p.add_argument("--num-scenes", type=int, required=True, help="piles in all splits together")
    p.add_argument("--out", type=Path, required=True, help="dataset folder")
    p.add_argument("--seed", type=int, default=0, help="dataset seed (default 0)")
    p.add_argument("--frames-per-scene", type=int, default=1,
                   help="frames per pile, removing one object from the top between frames (default 1)")
    p.add_argument("--num-objects", type=int, default=10, help="objects per pile (default 10)")
    p.add_argument("--width", type=int, default=320, help="image width, pixels (default 320)")
    p.add_argument("--height", type=int, default=240, help="image height, pixels (default 240)")
    p.add_argument("--val-fraction", type=float, default=0.1, help="share of piles in val (default 0.1)")
    p.add_argument("--test-fraction", type=float, default=0.1, help="share of piles in test (default 0.1)")
    p.add_argument("--no-depth", dest="write_depth", action="store_false", help="do not write depth images")
    add_objects_option(p)
    _classes(p)
    p.add_argument("--overwrite", action="store_true", help="replace a dataset already in --out")
    p.add_argument("--resume", action="store_true",
                   help="finish a killed build in --out (same options): same files as an uninterrupted build")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local: this process (default); ray: scenes as tasks on Ray actors, same bytes")
    p.add_argument("--address", type=str, default=None,
                   help="with --backend ray: the cluster (auto, HOST:PORT or ray://HOST:PORT; default: a Ray "
                        "instance on this machine for the run)")
    p.add_argument("--workers", type=int, default=None, help="with --backend ray: actors (default: all CPUs)")
    _progress(p)
    p.set_defaults(func=run_sim)


def run_sim(args: argparse.Namespace) -> int:
    from pilepick.data.sim_dataset import SimDatasetConfig, build_sim_dataset

    config = SimDatasetConfig(num_scenes=args.num_scenes, frames_per_scene=args.frames_per_scene,
                              num_objects=args.num_objects, width=args.width, height=args.height, seed=args.seed,
                              val_fraction=args.val_fraction, test_fraction=args.test_fraction,
                              write_depth=args.write_depth, allow_duplicates=args.allow_duplicates)
    summary = build_sim_dataset(args.out, config, catalog=_catalog(args), overwrite=args.overwrite,
                                resume=args.resume, progress=args.progress, backend=args.backend,
                                workers=args.workers, address=args.address)
    for name, split in summary.splits.items():
        skipped = f", {len(split.skipped_seeds)} skipped" if split.skipped_seeds else ""
        print(f"{name:5s}: {len(split.pile_seeds)} piles, {split.num_images} images, "
              f"{split.num_instances} instances{skipped}")
    print(f"wrote {args.out}/ in {summary.wall_time:.1f} s ({summary.num_scenes / summary.wall_time:.1f} scenes/s)")
    return 0


def _register_items(inner: argparse._SubParsersAction) -> None:
    p = inner.add_parser("items", help="instance images of every object on black, with masks (ItemData)")
    p.add_argument("--out", type=Path, required=True, help="item folder")
    p.add_argument("--views", type=int, default=6, help="views per object (default 6)")
    p.add_argument("--size", type=int, default=160, help="side of each square view, pixels (default 160)")
    p.add_argument("--seed", type=int, default=0, help="seed of poses, lights and noise (default 0)")
    source = p.add_mutually_exclusive_group()
    source.add_argument("--objects", "--assets", "--external", dest="objects", type=Path, default=None,
                        metavar="DIR", help=OBJECTS_HELP + " (--external too)")
    source.add_argument("--from-photos", type=Path, default=None,
                        help="folder of photos on a dark background (a subfolder per object): extract masks "
                             "instead of rendering")
    add_mesh_options(p)
    p.add_argument("--method", choices=("threshold", "cnn"), default="cnn",
                   help="mask extraction for --from-photos (default cnn)")
    _classes(p)
    _cnn_iterations(p)
    _progress(p)
    p.set_defaults(func=run_items)


def run_items(args: argparse.Namespace) -> int:
    from pilepick.data.items import ItemsConfig, items_from_photos, render_items, write_items

    if args.from_photos is not None:
        if args.classes is not None:
            from pilepick.core.errors import InvalidArgumentError

            raise InvalidArgumentError("--classes selects catalog objects; it cannot be used with --from-photos")

        items = items_from_photos(args.from_photos, args.method, cnn=_cnn_config(args), progress=args.progress)
    else:
        objects = _catalog(args)
        config = ItemsConfig(views=args.views, size=args.size, seed=args.seed)
        items = render_items(objects, config, progress=args.progress)
    index = write_items(args.out, items)
    print(f"wrote {len(items.objects)} objects, {items.num_views} views ({items.info.get('mask_source')} masks) "
          f"to {args.out}/ (index {index.name})")
    return 0


def _register_masks(inner: argparse._SubParsersAction) -> None:
    p = inner.add_parser("masks", help="foreground masks for a folder of images on a dark background")
    p.add_argument("images", type=Path, help="folder of images (searched recursively)")
    p.add_argument("--out", type=Path, required=True, help="mask folder (same relative paths, .png)")
    p.add_argument("--method", choices=("threshold", "cnn"), default="cnn", help="extraction method (default cnn)")
    p.add_argument("--seed", type=int, default=0, help="CNN seed (default 0)")
    _cnn_iterations(p)
    _progress(p)
    p.set_defaults(func=run_masks)


def run_masks(args: argparse.Namespace) -> int:
    from pilepick.data.foreground import extract_folder_masks

    paths = extract_folder_masks(args.images, args.out, args.method, cnn=_cnn_config(args), progress=args.progress)
    print(f"wrote {len(paths)} {args.method} masks to {args.out}/")
    return 0


def _register_synth(inner: argparse._SubParsersAction) -> None:
    p = inner.add_parser("synth", help="synthetic piles stacked from instance images onto the empty bin")
    p.add_argument("--num-images", type=int, required=True, help="images to write")
    p.add_argument("--out", type=Path, required=True, help="dataset folder")
    p.add_argument("--items", type=Path, default=None,
                   help="item folder (default: render the items of --objects, 6 views each)")
    add_objects_option(p, duplicates=False, help=OBJECTS_HELP + "; without --items its items are rendered")
    p.add_argument("--seed", type=int, default=0, help="stream seed (default 0)")
    p.add_argument("--width", type=int, default=320, help="image width, pixels (default 320)")
    p.add_argument("--height", type=int, default=240, help="image height, pixels (default 240)")
    p.add_argument("--max-objects", type=int, default=16, help="most pastes per image (default 16)")
    p.add_argument("--object-area", type=float, default=None,
                   help="resize every cut-out to this area, pixels (default: the sim top view's scale)")
    p.add_argument("--authors-augmentation", action="store_true",
                   help="the authors' code's synthesis: stack until 90%% coverage or --max-objects, R/G x{1, 1.5} "
                        "and S, V x{0.5, 2} at p 0.3, blur 0.3, whole-image colour and affine at p 0.8")
    p.add_argument("--overwrite", action="store_true", help="replace a dataset already in --out")
    _progress(p)
    p.set_defaults(func=run_synth)


def run_synth(args: argparse.Namespace) -> int:
    from pilepick.data.items import read_items, render_items
    from pilepick.data.synthesis import AugmentConfig, SynthConfig, build_synth_dataset

    if args.items is not None and args.objects is not None:
        from pilepick.core.errors import InvalidArgumentError

        raise InvalidArgumentError("give --items (rendered or photographed items) or --objects, not both")
    items = read_items(args.items) if args.items is not None else render_items(load_objects_arg(args),
                                                                                 progress=args.progress)
    sizes = dict(width=args.width, height=args.height, max_objects=args.max_objects, object_area=args.object_area)
    config = SynthConfig.authors_code(**sizes) if args.authors_augmentation else SynthConfig(
        augment=AugmentConfig(), **sizes)
    summary = build_synth_dataset(args.out, args.num_images, items, config, seed=args.seed,
                                  overwrite=args.overwrite, progress=args.progress)
    print(f"wrote {summary.num_images} images, {summary.num_instances} instances to {args.out}/ in "
          f"{summary.wall_time:.1f} s")
    return 0
