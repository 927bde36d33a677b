"""A small scanned-like object set in the obj2mjcf layout, made with trimesh: to try ``--objects``.

Each object gets a folder ``<name>/`` with ``<name>.obj`` (a dense, textured visual mesh: its
convex hull has hundreds of vertices, like a scan's), ``material.mtl``, a PNG texture, optional
``<name>_collision_<k>.obj`` convex parts and a ``metadata.json`` (mass, display name, ...).
Meshes are in metres, centred on the origin; the set is deterministic for a seed. The README's
workflow, the end-to-end test and ``benchmarks/sim.py`` use it.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pilepick.core.io import atomic_write_bytes
from pilepick.core.errors import InvalidArgumentError

__all__ = ["DEMO_OBJECTS", "DemoObject", "write_demo_set"]


@dataclass(frozen=True)
class DemoObject:
    """One object of the demo set.

    Attributes:
        name: folder and class name.
        shape: ``box`` (x, y, z extents), ``cylinder`` (radius, height), ``sphere`` (radius),
            ``capsule`` (radius, height of the straight part) or ``dumbbell`` (ball radius, bar
            length; two convex collision parts are written for it). Metres.
        dims: the shape's dimensions, metres.
        mass: kg, written to ``metadata.json`` (None: no mass, the loader guesses one).
        colour: RGB of the texture, 0..255.
        metadata: more ``metadata.json`` keys (friction, display_name, scale).
    """

    name: str
    shape: str
    dims: tuple[float, ...]
    mass: float | None
    colour: tuple[int, int, int]
    metadata: dict[str, Any] = field(default_factory=dict)


#: Six household-sized objects, 0.05-0.9 kg (a cracker box, a soup can, a ball, a bottle, a
#: heavy block and a two-part dumbbell).
DEMO_OBJECTS: tuple[DemoObject, ...] = (
    DemoObject("cracker_box", "box", (0.16, 0.06, 0.21), 0.45, (200, 60, 40)),
    DemoObject("soup_can", "cylinder", (0.033, 0.10), 0.35, (220, 200, 60)),
    DemoObject("foam_ball", "sphere", (0.035,), 0.05, (60, 160, 220)),
    DemoObject("bottle", "capsule", (0.03, 0.12), 0.25, (80, 200, 120), {"friction": 0.6}),
    DemoObject("iron_block", "box", (0.07, 0.05, 0.05), 0.9, (120, 120, 130), {"display_name": "iron_block"}),
    DemoObject("dumbbell", "dumbbell", (0.025, 0.08), 0.3, (150, 80, 180)),
)


def write_demo_set(folder: Path | str, objects: Sequence[DemoObject] = DEMO_OBJECTS, *, seed: int = 0) -> Path:
    """Write ``objects`` into ``folder`` (created; existing object folders are overwritten).

    ``seed`` draws the texture's stripes and the visual mesh's scan noise (0.3 mm). Returns ``folder``.
    """
    import trimesh

    if not objects:
        raise InvalidArgumentError("objects must hold at least one DemoObject")
    root = Path(folder)
    rng = np.random.default_rng(seed)
    for obj in objects:
        if obj.shape not in _SHAPES:
            raise InvalidArgumentError(f"unknown demo shape {obj.shape!r} of {obj.name!r}; expected one of "
                                       f"{sorted(_SHAPES)}")
        visual, parts = _SHAPES[obj.shape](trimesh, obj.dims)
        visual.vertices += rng.normal(scale=3e-4, size=visual.vertices.shape)
        _write_textured(root / obj.name, obj.name, visual, _texture(obj.colour, rng))
        for k, part in enumerate(parts):
            atomic_write_bytes(root / obj.name / f"{obj.name}_collision_{k}.obj",
                               trimesh.exchange.obj.export_obj(part, include_texture=False).encode())
        meta = dict(obj.metadata)
        if obj.mass is not None:
            meta["mass"] = obj.mass
        if meta:
            atomic_write_bytes(root / obj.name / "metadata.json", (json.dumps(meta, indent=1) + "\n").encode())
    return root


def _box(trimesh: Any, dims: tuple[float, ...]) -> tuple[Any, list[Any]]:
    mesh = trimesh.creation.box(dims)
    for _ in range(4):  # dense like a scan: 1.5k vertices
        mesh = mesh.subdivide()
    return mesh, []


def _cylinder(trimesh: Any, dims: tuple[float, ...]) -> tuple[Any, list[Any]]:
    return trimesh.creation.cylinder(radius=dims[0], height=dims[1], sections=128), []


def _sphere(trimesh: Any, dims: tuple[float, ...]) -> tuple[Any, list[Any]]:
    return trimesh.creation.icosphere(subdivisions=3, radius=dims[0]), []


def _capsule(trimesh: Any, dims: tuple[float, ...]) -> tuple[Any, list[Any]]:
    return trimesh.creation.capsule(radius=dims[0], height=dims[1], count=(48, 48)), []


def _dumbbell(trimesh: Any, dims: tuple[float, ...]) -> tuple[Any, list[Any]]:
    radius, length = dims
    halves = []
    turn = trimesh.transformations.rotation_matrix(np.pi / 2, (0.0, 1.0, 0.0))
    for side in (-1.0, 1.0):
        ball = trimesh.creation.icosphere(subdivisions=3, radius=radius)
        ball.apply_translation((side * length / 2, 0.0, 0.0))
        bar = trimesh.creation.cylinder(radius=radius * 0.4, height=length / 2, sections=48)
        bar.apply_transform(turn)
        bar.apply_translation((side * length / 4, 0.0, 0.0))
        halves.append((ball, bar))
    visual = trimesh.util.concatenate([m for half in halves for m in half])
    return visual, [trimesh.util.concatenate(list(half)).convex_hull for half in halves]


_SHAPES: dict[str, Callable[[Any, tuple[float, ...]], tuple[Any, list[Any]]]] = {
    "box": _box, "cylinder": _cylinder, "sphere": _sphere, "capsule": _capsule, "dumbbell": _dumbbell}


def _texture(colour: tuple[int, int, int], rng: np.random.Generator) -> np.ndarray:
    """(64, 64, 3) uint8 RGB: the colour with darker stripes of a random period."""
    period = int(rng.integers(6, 16))
    img = np.empty((64, 64, 3), np.uint8)
    img[:] = colour
    img[(np.arange(64) // period) % 2 == 1] = (np.array(colour) * 0.6).astype(np.uint8)
    return img


def _write_textured(folder: Path, name: str, mesh: Any, rgb: np.ndarray) -> None:
    """``folder/name.obj`` with cylindrical UVs, its ``material.mtl`` and PNG texture."""
    import trimesh
    from PIL import Image

    v = mesh.vertices
    span = np.ptp(v[:, 2]) or 1.0
    uv = np.column_stack([np.arctan2(v[:, 1], v[:, 0]) / (2 * np.pi) + 0.5, (v[:, 2] - v[:, 2].min()) / span])
    mesh.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.fromarray(rgb))
    text, files = trimesh.exchange.obj.export_obj(mesh, include_texture=True, return_texture=True,
                                                  mtl_name="material.mtl")
    for file_name, data in files.items():
        atomic_write_bytes(folder / file_name, data)
    atomic_write_bytes(folder / f"{name}.obj", text.encode())
