"""The ``pilepick`` command line: one module per subcommand, each with a ``register(subparsers)``.

Subcommands:
    pile       build one pile, write its images, annotations and an overlay, print its instances.
    pick-demo  pick the top-most object of a pile several times; write picks.json and pick.gif.
    bench      compare picking policies on the same seeded piles (the main job).
    dataset    build training data: sim piles, instance images, foreground masks, synthetic piles.
    show       draw one image of a dataset with its visible and occluded masks.
    train      train the relook (or softmax) segmenter on annotated or synthetic piles.
    eval       score trained segmenter weights on a dataset split (mPQ, mSQ, mDQ, mAP).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import pilepick  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from pilepick.cli import bench, dataset, eval, pick_demo, pile, show, train
from pilepick.errors import PilepickError

COMMANDS = (pile, pick_demo, bench, dataset, show, train, eval)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pilepick", description="A physics-simulated benchmark for picking a target from a pile.")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pilepick`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except PilepickError as exc:
        print(f"pilepick {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
