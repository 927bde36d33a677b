"""``pilepick sweep``: benchmark every cell of a grid (policies x num_objects x difficulty x perception
x robot) on either backend; resumable; one table and one plot per sweep."""

from __future__ import annotations

import argparse
from pathlib import Path

from pilepick.cli.bench import add_backend_options

# Grid fields given as comma-separated flags (each parsed into a tuple by argparse).
_GRID_FLAGS = ("policies", "num_objects", "difficulty", "perception", "robot")


def _names(text: str) -> tuple[str, ...]:
    """``"any,occluded"`` -> ``("any", "occluded")`` (argparse type; blanks dropped)."""
    return tuple(item.strip() for item in text.split(",") if item.strip())


def _specs(text: str) -> tuple[str, ...]:
    """Comma-separated policy or perception specs, each optionally with options (argparse type; see
    :func:`pilepick.core.spec.split_spec_list`): ``"greedy,occlusion:surface=top,filters=1"``."""
    from pilepick.core.spec import split_spec_list

    return split_spec_list(text)


def _counts(text: str) -> tuple[int, ...]:
    """``"6,10,14"`` -> ``(6, 10, 14)`` (argparse type)."""
    try:
        return tuple(int(item) for item in _names(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of whole numbers, got {text!r}") from None


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="benchmark a grid of policies x num_objects x difficulty x perception x robot "
                                     "(resumable; local or Ray)")
    p.add_argument("--grid", type=Path, default=None,
                   help="a .json/.yaml grid file (keys: policies, num_objects, difficulty, perception, robot, "
                        "episodes, seed); flags given as well override its entries")
    p.add_argument("--policies", type=_specs, default=None,
                   help="comma-separated policies (default greedy,occlusion)")
    p.add_argument("--num-objects", type=_counts, default=None, help="comma-separated objects per pile (default 10)")
    p.add_argument("--difficulty", type=_names, default=None, help="comma-separated: any, occluded (default occluded)")
    p.add_argument("--perception", type=_specs, default=None,
                   help="comma-separated perceptions, each optionally with settings: "
                        "oracle,relook:proposals=200,score_threshold=0.3 (default oracle)")
    p.add_argument("--robot", type=_names, default=None, help="comma-separated: arm, floating (default floating)")
    p.add_argument("--episodes", type=int, default=None, help="episodes per cell (default 20)")
    p.add_argument("--seed", type=int, default=None, help="seed of episode 0 of every cell (default 0)")
    add_backend_options(p)
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
    p.add_argument("--out", type=Path, default=Path("out/sweep"),
                   help="output folder (default out/sweep); rerun with the same folder to resume")
    p.set_defaults(func=run)


def grid_of(args: argparse.Namespace):  # -> SweepGrid
    """The grid of ``--grid`` (if any) with the flags given on top; every value is checked here."""
    from dataclasses import asdict

    from pilepick.bench.sweep import SweepGrid, grid_from_mapping, read_grid_mapping

    values = read_grid_mapping(args.grid) if args.grid is not None else asdict(SweepGrid())
    for name in (*_GRID_FLAGS, "episodes", "seed"):
        if getattr(args, name) is not None:
            values[name] = getattr(args, name)
    return grid_from_mapping(values)


def run(args: argparse.Namespace) -> int:
    from pilepick.bench.sweep import run_sweep, sweep_table

    grid = grid_of(args)  # every name is checked here, before anything runs
    cells = grid.cells()
    print(f"sweep: {len(cells)} cells x {grid.episodes} episodes on the {args.backend} backend -> {args.out}")
    result = run_sweep(grid, args.out, backend=args.backend, address=args.address, workers=args.workers,
                       progress=args.progress)
    print(sweep_table(result.cells, result.summaries))
    print(f"\nran {len(result.ran)} cells, skipped {len(result.skipped)} already finished; wrote "
          f"{args.out}/sweep.md, sweep.png and cells/*.json")
    return 0
