"""The ``pilepick`` command line: one module per subcommand, each with a ``register(subparsers)``.

Subcommands:
    pile       build one pile, write its images, annotations and an overlay, print its instances.
    pick-demo  pick the top-most object of a pile several times; write picks.json and pick.gif.
    bench      compare picking policies on the same seeded piles (the main job).
    compare    two bench runs on the same seeds, episode by episode (paired sign tests).
    sweep      benchmark a grid of policies x piles x perceptions x robots, resumable, local or Ray.
    dataset    build training data: sim piles, instance images, foreground masks, synthetic piles.
    show       draw one image of a dataset with its visible and occluded masks.
    train      train the relook (or softmax) segmenter on annotated or synthetic piles.
    eval       score trained segmenter weights on a dataset split (mPQ, mSQ, mDQ, mAP).
    weights    describe a weights file; write a float16 copy of it (--half).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import pilepick  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from pilepick.cli import bench, compare, dataset, eval, pick_demo, pile, show, sweep, train, weights
from pilepick.core.errors import PilepickError

COMMANDS = (pile, pick_demo, bench, compare, sweep, dataset, show, train, eval, weights)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pilepick", description="A physics-simulated benchmark for picking a target from a pile.")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.register(sub)
    return parser


# Options checked here for every subcommand that has them (by argparse dest): the lowest value allowed.
MINIMUM = {"seed": 0, **{name: 1 for name in (
    "threads", "workers", "width", "height", "episodes", "num_objects", "num_scenes", "num_images", "picks",
    "iters", "batch_size", "views", "size", "frames_per_scene", "gif_every", "max_images", "max_objects",
    "val_every", "val_images", "checkpoint_every", "cnn_iterations")}}


def check_ranges(args: argparse.Namespace) -> str | None:
    """The first option of :data:`MINIMUM` below its minimum, as a message, or None."""
    for dest, lowest in MINIMUM.items():
        value = getattr(args, dest, None)
        if value is not None and value < lowest:
            flag = "--" + dest.replace("_", "-")
            return f"{flag} {value} must be >= {lowest}"
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pilepick`` console script; returns the exit status.

    Bad input never gives a traceback: a usage error, an option out of range (:data:`MINIMUM`), a
    pilepick error or an OS error (e.g. ``--out`` at an existing file, under a file, or in a
    read-only folder) prints ``pilepick CMD: error: ...`` and returns 2.
    """
    args = build_parser().parse_args(argv)
    prefix = f"pilepick {args.command}: error:"
    problem = check_ranges(args)
    if problem is not None:
        print(f"{prefix} {problem}", file=sys.stderr)
        return 2
    try:
        return int(args.func(args))
    except PilepickError as exc:
        print(f"{prefix} {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"{prefix} {_describe_os_error(exc)}", file=sys.stderr)
        return 2


def _describe_os_error(exc: OSError) -> str:
    """``<reason>: <path>`` of an OS error, e.g. ``Not a directory: out/file.png/x``."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    paths = [str(p) for p in (exc.filename, exc.filename2) if p is not None]
    return f"{reason}: {' -> '.join(paths)}" if paths else reason


if __name__ == "__main__":
    sys.exit(main())
