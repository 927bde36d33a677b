"""``pilepick weights``: what a weights file holds, and a float16 copy of it for committing."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("weights", help="describe a segmenter weights file; --half writes a float16 copy")
    p.add_argument("path", type=Path, help="weights file (OUT/best.pt of pilepick train)")
    p.add_argument("--half", type=Path, default=None, metavar="OUT",
                   help="write a copy with float16 tensors to OUT (half the size; config, classes and metadata "
                        "kept, and the source's sha256 recorded); refused where OUT exists or is the source")
    p.add_argument("--overwrite", action="store_true",
                   help="with --half: replace an existing OUT (even the source itself: its float32 weights are lost)")
    p.set_defaults(func=run)


def check_half_destination(source: Path, destination: Path, overwrite: bool) -> None:
    """InvalidArgumentError unless the float16 copy may be written to ``destination``: a file that
    exists (the source itself above all, whose float32 weights would be lost) needs ``overwrite``."""
    from pilepick.core.errors import InvalidArgumentError

    if overwrite or not destination.exists():
        return
    if destination.resolve() == source.resolve():
        raise InvalidArgumentError(f"--half {destination} is the source file: its float32 weights would be replaced "
                                   "by their float16 copy; write the copy elsewhere, or pass --overwrite to replace "
                                   "them")
    raise InvalidArgumentError(f"--half {destination} already exists; choose another file or pass --overwrite to "
                               "replace it")


def run(args: argparse.Namespace) -> int:
    from pilepick.core.errors import InvalidArgumentError
    from pilepick.segment.backbone import count_parameters
    from pilepick.segment.weights import half_copy, load_weights

    if args.overwrite and args.half is None:
        raise InvalidArgumentError("--overwrite is only used with --half OUT")
    if args.half is not None:
        check_half_destination(args.path, args.half, args.overwrite)
    model, config, metadata = load_weights(args.path)
    mpq = (metadata.get("val") or {}).get("mpq")
    print(f"{args.path}: {config.variant} {config.backbone} width {config.base_width}, res5 "
          f"{config.res5_channels or 'default'} channels, {config.min_size} x {config.max_size} px, "
          f"{config.num_classes} classes (fingerprint {metadata.get('class_fingerprint', 'none')}), "
          f"{count_parameters(model):,} parameters, {args.path.stat().st_size / 2**20:.1f} MiB; "
          f"iteration {metadata.get('iteration')}, val mPQ {'n/a' if mpq is None else f'{mpq:.3f}'}"
          + _training_time(metadata.get("train_seconds")))
    if args.half is not None:
        out = half_copy(args.path, args.half)
        print(f"wrote {out} ({out.stat().st_size / 2**20:.1f} MiB, float16 tensors)")
    return 0


def _training_time(seconds: object) -> str:
    """``", trained 1 h 05 min"`` from ``last.pt``'s ``train_seconds`` (empty when absent)."""
    if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or not seconds >= 0:
        return ""
    minutes = round(seconds / 60)
    return f", trained {minutes // 60} h {minutes % 60:02d} min" if minutes >= 60 else f", trained {minutes} min"
