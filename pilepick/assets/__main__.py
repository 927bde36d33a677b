"""Command line: ``python -m pilepick.assets {generate,list}``.

``generate [--out DIR] [--names N ...]`` writes the catalog (default
``<repo>/assets/objects``); ``list [--root DIR]`` prints name, class id, mass
(kg), size (cm) and number of collision parts.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from pilepick.core.errors import PilepickError


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m pilepick.assets", description="pilepick object catalog")
    sub = parser.add_subparsers(dest="command", required=True)
    gen = sub.add_parser("generate", help="generate the ARC2017 catalog meshes, textures and catalog.json")
    gen.add_argument("--out", default=None, help="output folder (default: <repo>/assets/objects)")
    gen.add_argument("--names", nargs="+", default=None, help="generate only these classes")
    lst = sub.add_parser("list", help="print the catalog as a table")
    lst.add_argument(
        "--root", default=None, help="assets or objects folder (default: $PILEPICK_ASSETS or <repo>/assets)"
    )
    return parser


def _table(catalog) -> str:  # noqa: ANN001 - a Catalog
    rows = [f"{'name':<26} {'id':>3} {'mass_kg':>8} {'size_cm (x y z)':>20} {'parts':>5}  kind"]
    for m in catalog:
        size = " ".join(f"{100 * v:5.1f}" for v in m.size)
        rows.append(f"{m.name:<26} {m.class_id:>3} {m.mass:>8.3f} {size:>20} {m.num_parts:>5}  {m.kind}")
    return "\n".join(rows)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit status."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "generate":
            from pilepick.assets.generate import generate_catalog

            catalog = generate_catalog(args.out, args.names)
            print(f"wrote {len(catalog)} objects to {catalog.root}")
        else:
            from pilepick.assets.catalog import load_catalog

            print(_table(load_catalog(args.root)))
    except PilepickError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
