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
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path

import pilepick  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from pilepick.cli import bench, compare, dataset, eval, pick_demo, pile, show, sweep, train, weights
from pilepick.core.errors import InvalidArgumentError, PilepickError
from pilepick.core.io import SIGPIPE_STATUS, stdout_closed
from pilepick.core.limits import MAX_BATCH_SIZE, MAX_EPISODES, check_at_most, check_threads, check_workers

COMMANDS = (pile, pick_demo, bench, compare, sweep, dataset, show, train, eval, weights)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pilepick", description="A physics-simulated benchmark for picking a target from a pile.")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.register(sub)
    _refuse_empty_paths(parser)
    return parser


def nonempty_path(text: str) -> Path:
    """``Path(text)``, refusing ``""`` (argparse type): ``Path("")`` is the current folder, which
    ``--out ""`` would fill without a word."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is an empty path; name a file or folder (. for this folder)")
    return Path(text)


def _refuse_empty_paths(parser: argparse.ArgumentParser) -> None:
    """Give every option and positional of type ``Path`` (in every subcommand) :func:`nonempty_path`."""
    for action in parser._actions:
        if action.type is Path:
            action.type = nonempty_path
        if isinstance(action, argparse._SubParsersAction):
            for subparser in action.choices.values():
                _refuse_empty_paths(subparser)


# Options checked here for every subcommand that has them (by argparse dest): the lowest value allowed.
MINIMUM = {"seed": 0, **{name: 1 for name in (
    "threads", "workers", "width", "height", "episodes", "num_objects", "num_scenes", "num_images", "picks",
    "iters", "batch_size", "views", "size", "frames_per_scene", "gif_every", "max_images", "max_objects",
    "val_every", "val_images", "checkpoint_every", "cnn_iterations")}}


def check_ranges(args: argparse.Namespace) -> str | None:
    """The first option below its minimum (:data:`MINIMUM`) or above its bound
    (:mod:`pilepick.core.limits`), as a message, or None."""
    for dest, lowest in MINIMUM.items():
        for value in _items(getattr(args, dest, None)):
            if value < lowest:
                return f"{_flag(dest)} {value} must be >= {lowest}"
    try:
        check_bounds(args)
    except InvalidArgumentError as exc:
        return str(exc)
    return None


def check_bounds(args: argparse.Namespace) -> None:
    """Raise InvalidArgumentError for ``--threads`` / ``--workers`` above the machine's cores, or
    ``--episodes`` / ``--batch-size`` above their caps (each message says why)."""
    check_threads("--threads", getattr(args, "threads", None))
    cluster = getattr(args, "backend", None) == "ray" and getattr(args, "address", None) is not None
    check_workers("--workers", getattr(args, "workers", None), cluster=cluster)
    check_at_most("--episodes", getattr(args, "episodes", None), MAX_EPISODES,
                  "every episode's row is kept for the results file; run more as several runs with other --seed values")
    check_at_most("--batch-size", getattr(args, "batch_size", None), MAX_BATCH_SIZE,
                  "a step holds every image of its batch and its activations at once (about 90 MB an image "
                  "at 320 x 240)")


def _items(value: object) -> Iterable[int]:
    """The ints of an option's value: itself, or each of a list (``sweep --num-objects 6,10``)."""
    values = value if isinstance(value, (list, tuple)) else (value,)
    return [v for v in values if isinstance(v, int) and not isinstance(v, bool)]


def _flag(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pilepick`` console script; returns the exit status.

    Bad input never gives a traceback: a usage error, an option out of range (:data:`MINIMUM`, and
    the bounds of :mod:`pilepick.core.limits`), a pilepick error or an OS error (e.g. ``--out`` at an
    existing file, under a file, in a read-only folder, or on a full disk) prints
    ``pilepick CMD: error: ...`` and returns 2. Ctrl-C prints ``pilepick CMD: interrupted`` and
    returns 130 (128 + SIGINT, as a shell reports it); every file is written atomically, so none is
    left half-written. A closed stdout (``pilepick bench | head``) stops it quietly with 141
    (128 + SIGPIPE).
    """
    args = build_parser().parse_args(argv)
    prefix = f"pilepick {args.command}: error:"
    problem = check_ranges(args)
    if problem is not None:
        print(f"{prefix} {problem}", file=sys.stderr)
        return 2
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _one_line_warning(args.command)
            status = int(args.func(args))
            sys.stdout.flush()  # here, so that a closed stdout is told apart below, not at exit
            return status
    except PilepickError as exc:
        print(f"{prefix} {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        if isinstance(exc, BrokenPipeError) and stdout_closed():
            return SIGPIPE_STATUS
        print(f"{prefix} {_describe_os_error(exc, getattr(args, 'out', None))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"pilepick {args.command}: interrupted", file=sys.stderr)
        return 130


def _one_line_warning(command: str):  # -> a warnings.showwarning
    """Print pilepick's own warnings as one line, ``pilepick CMD: warning: ...`` (those of other
    libraries keep Python's format, which names their source)."""
    default = warnings.showwarning
    script = Path(sys.argv[0]) if sys.argv and sys.argv[0] else None  # the console script: a warning's caller
    own = (str(Path(__file__).resolve().parent.parent),
           *([str(script.resolve())] if script is not None and script.is_file() else []))

    def show(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001 (showwarning's)
        if not str(Path(filename).resolve()).startswith(own):
            return default(message, category, filename, lineno, file, line)
        print(f"pilepick {command}: warning: {message}", file=sys.stderr if file is None else file)

    return show


def _describe_os_error(exc: OSError, out: Path | None = None) -> str:
    """``<reason>: <path>`` of an OS error, e.g. ``Not a directory: out/file.png/x``.

    An error without a path (a failed write: ``No space left on device``) names the command's
    output ``out`` instead, when it has one.
    """
    reason = exc.strerror or str(exc) or type(exc).__name__
    paths = [str(p) for p in (exc.filename, exc.filename2) if p is not None]
    if paths:
        return f"{reason}: {' -> '.join(paths)}"
    return f"{reason} (while writing {out})" if out is not None else reason


if __name__ == "__main__":
    sys.exit(main())
