"""The ``--objects DIR`` option (with ``--max-texture-size`` and ``--max-visual-faces``) and
``--allow-duplicates``, shared by the commands that make piles or need classes."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from pilepick.assets.derived import DEFAULT_MAX_TEXTURE_SIZE, DEFAULT_MAX_VISUAL_FACES

if TYPE_CHECKING:
    from pilepick.assets import Catalog

OBJECTS_HELP = ("object set: an external set (one subfolder per object, obj2mjcf layout, optional metadata.json) "
                "or a generated catalog folder (default: the committed catalog); --assets is an alias")


def add_objects_option(p: argparse.ArgumentParser, *, duplicates: bool = True, help: str = OBJECTS_HELP) -> None:
    """Add ``--objects DIR`` (alias ``--assets``), its :func:`add_mesh_options` and, with
    ``duplicates``, ``--allow-duplicates``."""
    p.add_argument("--objects", "--assets", dest="objects", type=Path, default=None, metavar="DIR", help=help)
    add_mesh_options(p)
    if duplicates:
        p.add_argument("--allow-duplicates", action="store_true",
                       help="let a class appear more than once in a pile (a small set can then fill one)")


def add_mesh_options(p: argparse.ArgumentParser) -> None:
    """Add ``--max-texture-size N|none`` and ``--max-visual-faces N|none``: how an external
    ``--objects`` set is lightened (see :func:`pilepick.assets.load_objects`)."""
    p.add_argument("--max-texture-size", type=_cap(1, "pixels"), default=DEFAULT_MAX_TEXTURE_SIZE, metavar="N|none",
                   help=f"with an external --objects set: resample larger textures to at most N pixels a side, "
                        f"once, into the cache (default {DEFAULT_MAX_TEXTURE_SIZE}; none: full size)")
    p.add_argument("--max-visual-faces", type=_cap(4, "triangles"), default=DEFAULT_MAX_VISUAL_FACES,
                   metavar="N|none",
                   help=f"with an external --objects set: simplify visual meshes of more than N triangles, once, "
                        f"into the cache; collision shapes are unchanged (default {DEFAULT_MAX_VISUAL_FACES}; "
                        "none: full meshes)")


def _cap(low: int, unit: str):  # -> Callable[[str], int | None]
    """argparse type of a cap: an int >= ``low``, or ``none``."""
    def parse(text: str) -> int | None:
        if text.strip().lower() == "none":
            return None
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < low:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low} ({unit}) or 'none', got {text!r}")
        return value

    return parse


def mesh_options(args: argparse.Namespace) -> dict[str, int | None]:
    """``max_texture_size`` and ``max_visual_faces`` of :func:`add_mesh_options`, as keywords of
    :func:`pilepick.assets.load_objects` (and fields of the bench and env configs)."""
    return {"max_texture_size": args.max_texture_size, "max_visual_faces": args.max_visual_faces}


def class_names(text: str | None, option: str = "--classes") -> tuple[str, ...] | None:
    """The comma-separated object names of ``--classes`` (None without it); InvalidArgumentError
    when the text names none."""
    if text is None:
        return None
    from pilepick.core.errors import InvalidArgumentError

    names = tuple(name.strip() for name in text.split(",") if name.strip())
    if not names:
        raise InvalidArgumentError(f"{option} {text!r} names no class; give comma-separated object names")
    return names


def load_objects_arg(args: argparse.Namespace) -> Catalog:
    """The catalog ``--objects`` names (the committed one without it), with the mesh options."""
    from pilepick.assets import load_objects

    return load_objects(args.objects, **mesh_options(args))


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
