"""``pilepick pile``: build one pile, write its images, annotations and overlay, print its instances."""

from __future__ import annotations

import argparse
import contextlib
import os
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from pilepick.cli.objects import add_objects_option, check_pile_fits, load_objects_arg

if TYPE_CHECKING:
    from pilepick.sim.ground_truth import GroundTruth


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("pile", help="build one pile and write rgb.png, depth.png, annotations.json, overlay.png")
    p.add_argument("--seed", type=int, default=0, help="pile seed (default 0)")
    p.add_argument("--num-objects", type=int, default=12, help="objects in the pile (default 12)")
    p.add_argument("--classes", type=str, default=None,
                   help="comma-separated class names instead of a random draw")
    p.add_argument("--width", type=int, default=None, help="image width, pixels (default 320)")
    p.add_argument("--height", type=int, default=None, help="image height, pixels (default 240)")
    add_objects_option(p)
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pilepick.data.scenes import write_scene
    from pilepick.data.visualize import draw_overlay
    from pilepick.core.io import write_rgb
    from pilepick.sim.ground_truth import render_ground_truth
    from pilepick.sim.pile import make_pile
    from pilepick.core.image_size import DEFAULT_SIZE
    from pilepick.sim.render import SceneRenderer

    with _staged(args.out) as stage:  # first: an --out at or under a file fails before the pile is built
        catalog = load_objects_arg(args)
        classes = [c.strip() for c in args.classes.split(",")] if args.classes else None
        if classes is None:
            check_pile_fits(catalog, args.num_objects, args.allow_duplicates)
        pile = make_pile(args.seed, None if classes else args.num_objects, classes, catalog=catalog,
                         allow_duplicates=args.allow_duplicates)
        width, height = args.width or DEFAULT_SIZE[0], args.height or DEFAULT_SIZE[1]
        with SceneRenderer(pile.scene, width, height) as renderer:
            gt = render_ground_truth(renderer)
        write_scene(stage, gt, catalog, extra={"seed": args.seed, "attempts": pile.attempts})
        labels = [inst.name for inst in gt.instances]
        write_rgb(stage / "overlay.png", draw_overlay(gt.rgb, gt.visible_masks, gt.occluded_masks, labels))
    print(format_instance_table(gt))
    print(f"\npile seed {args.seed}: {len(gt.instances)} objects, settled in {pile.settle_time:.2f} s sim "
          f"({pile.wall_time:.3f} s wall, {pile.attempts} drop(s)); wrote {args.out}/")
    return 0


@contextlib.contextmanager
def _staged(out: Path) -> Iterator[Path]:
    """A hidden folder in ``out`` (created, with its parents) to write the pile's files into; at the
    end they are renamed into ``out`` (each rename is atomic). On any failure (a full disk, Ctrl-C)
    the folder is removed, and ``out`` too when it was made here and is empty: no partial pile is left."""
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    stage = out / f".pile.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        stage.mkdir()
        yield stage
        for path in sorted(stage.iterdir()):
            os.replace(path, out / path.name)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        if created:
            with contextlib.suppress(OSError):
                out.rmdir()  # only when empty
        raise
    stage.rmdir()


def format_instance_table(gt: GroundTruth) -> str:
    """A text table of the instances: class, occlusion ratio, occluders and supports."""
    names = [inst.name for inst in gt.instances]
    rows = [("#", "class", "visible px", "occluded", "occluded by", "rests on")]
    for pos, inst in enumerate(gt.instances):
        occluders = ", ".join(f"{names[j]} ({gt.occlusion.inter_ratio[j, pos]:.2f})"
                              for j in gt.occlusion.occluders(pos)) or "-"
        supports = [names[j] for j in gt.support.supporters(pos)]
        if gt.support.on_container[pos]:
            supports.append("bin")
        rows.append((str(pos), inst.name, str(int(inst.visible.sum())), f"{inst.occlusion_ratio:.2f}",
                     occluders, ", ".join(supports) or "-"))
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
