"""The ``--objects DIR`` and ``--allow-duplicates`` options shared by the commands that make piles or need classes."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pilepick.assets import Catalog

OBJECTS_HELP = ("object set: an external set (one subfolder per object, obj2mjcf layout, optional metadata.json) "
                "or a generated catalog folder (default: the committed catalog); --assets is an alias")


def add_objects_option(p: argparse.ArgumentParser, *, duplicates: bool = True, help: str = OBJECTS_HELP) -> None:
    """Add ``--objects DIR`` (alias ``--assets``) and, with ``duplicates``, ``--allow-duplicates``."""
    p.add_argument("--objects", "--assets", dest="objects", type=Path, default=None, metavar="DIR", help=help)
    if duplicates:
        p.add_argument("--allow-duplicates", action="store_true",
                       help="let a class appear more than once in a pile (a small set can then fill one)")


def load_objects_arg(args: argparse.Namespace) -> Catalog:
    """The catalog ``--objects`` names (the committed one without it)."""
    from pilepick.assets import load_objects

    return load_objects(args.objects)


def check_data_classes(catalog: Catalog, classes: dict[int, str], what: str) -> None:
    """Raise InvalidArgumentError unless every class (id -> name) of the data ``what`` is the set's."""
    from pilepick.core.errors import InvalidArgumentError

    names = {m.class_id: m.name for m in catalog}
    wrong = [f"{cid} {name!r} (the set: {names.get(cid)!r})" for cid, name in sorted(classes.items())
             if names.get(cid) != name]
    if wrong:
        raise InvalidArgumentError(f"the classes of {what} are not those of --objects {catalog.root}: "
                                   f"{', '.join(wrong[:5])}; expected data built from the same set")


def check_pile_fits(catalog: Catalog, num_objects: int, allow_duplicates: bool) -> None:
    """InvalidArgumentError, before any pile is built, when ``--num-objects`` exceeds the set's
    classes and ``--allow-duplicates`` is not given (a pile holds each class once by default)."""
    from pilepick.core.errors import InvalidArgumentError

    if num_objects > len(catalog) and not allow_duplicates:
        raise InvalidArgumentError(
            f"--num-objects {num_objects} exceeds the {len(catalog)} classes of the object set {catalog.root}: give "
            f"--num-objects {len(catalog)} or fewer, or --allow-duplicates to let a class appear more than once")
