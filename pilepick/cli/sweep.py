"""``pilepick sweep``: benchmark every cell of a grid (policies x num_objects x difficulty x perception
x robot) on either backend; resumable; one table and one plot per sweep."""

from __future__ import annotations

import argparse
from pathlib import Path

from pilepick.cli.bench import add_backend_options

# Grid flags: (flag, grid field, element type).
_GRID_FLAGS = (("--policies", "policies", str), ("--num-objects", "num_objects", int),
               ("--difficulty", "difficulty", str), ("--perception", "perception", str), ("--robot", "robot", str))


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="benchmark a grid of policies x num_objects x difficulty x perception x robot "
                                     "(resumable; local or Ray)")
    p.add_argument("--grid", type=Path, default=None,
                   help="a .json/.yaml grid file (keys: policies, num_objects, difficulty, perception, robot, "
                        "episodes, seed); flags given as well override its entries")
    p.add_argument("--policies", type=str, default=None, help="comma-separated policies (default greedy,occlusion)")
    p.add_argument("--num-objects", type=str, default=None, help="comma-separated objects per pile (default 10)")
    p.add_argument("--difficulty", type=str, default=None, help="comma-separated: any, occluded (default occluded)")
    p.add_argument("--perception", type=str, default=None, help="comma-separated perceptions (default oracle)")
    p.add_argument("--robot", type=str, default=None, help="comma-separated: arm, floating (default floating)")
    p.add_argument("--episodes", type=int, default=None, help="episodes per cell (default 20)")
    p.add_argument("--seed", type=int, default=None, help="seed of episode 0 of every cell (default 0)")
    add_backend_options(p)
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
    p.add_argument("--out", type=Path, default=Path("out/sweep"),
                   help="output folder (default out/sweep); rerun with the same folder to resume")
    p.set_defaults(func=run)


def grid_of(args: argparse.Namespace):  # -> SweepGrid
    """The grid of ``--grid`` (if any) with the flags given on top."""
    from dataclasses import asdict

    from pilepick.bench.sweep import SweepGrid, grid_from_mapping, load_grid
    from pilepick.core.errors import InvalidArgumentError

    values = asdict(load_grid(args.grid) if args.grid is not None else SweepGrid())
    for flag, name, kind in _GRID_FLAGS:
        text = getattr(args, name)
        if text is None:
            continue
        items = [item.strip() for item in text.split(",") if item.strip()]
        try:
            values[name] = [kind(item) for item in items]
        except ValueError:
            raise InvalidArgumentError(f"{flag} {text!r} must be a comma-separated list of {kind.__name__}") from None
    for name in ("episodes", "seed"):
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
