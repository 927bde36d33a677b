"""Procedural low-poly shapes of the 40 ARC2017 objects.

Every object is a list of convex parts (``trimesh.Trimesh``) in a build frame,
in metres. The generator later moves the parts so that the origin is the
centre of mass. The build frame puts each object in its most stable resting
pose: the smallest extent along z for flat and boxy items, elongated items
lying along x, and upright only where that is how the object rests (cups, the
wine glass). The +z face is the one the texture pattern is projected onto.

All parts are built as convex hulls of point sets, so they are convex by
construction, and each keeps well under 200 vertices.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import trimesh

from pilepick.assets.catalog import ARC2017_NAMES, _unknown_name_message
from pilepick.core.errors import UnknownNameError

CM = 0.01  # metres per centimetre; sizes below are written in cm for readability

Vec3 = tuple[float, float, float]
Parts = list[trimesh.Trimesh]

SHAPE_KINDS = ("flat", "elongated", "round", "boxy", "nonconvex")


# --------------------------------------------------------------------------
# Convex primitives. Sizes in centimetres, results in metres.
# --------------------------------------------------------------------------


def _hull(points_cm: np.ndarray) -> trimesh.Trimesh:
    """Convex hull of points given in cm, returned in metres."""
    return trimesh.convex.convex_hull(np.asarray(points_cm, dtype=float) * CM)


def _axis_frame(points: np.ndarray, axis: str) -> np.ndarray:
    """Map points built along z onto ``axis`` ('x', 'y' or 'z')."""
    if axis == "z":
        return points
    if axis == "x":
        return points[:, [2, 0, 1]]
    if axis == "y":
        return points[:, [1, 2, 0]]
    raise ValueError(f"axis must be 'x', 'y' or 'z', got {axis!r}")


def box(extents: Vec3, center: Vec3 = (0.0, 0.0, 0.0), chamfer: float = 0.0) -> trimesh.Trimesh:
    """Axis-aligned box of ``extents`` (cm) centred at ``center`` (cm).

    ``chamfer`` (cm) cuts the edges so the box reads as a soft pack or a bar
    of soap instead of a sharp block.
    """
    half = np.asarray(extents, dtype=float) / 2.0
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    if chamfer <= 0.0:
        points = signs * half
    else:
        c = min(chamfer, *(half * 0.9))
        inset = np.eye(3) * c
        points = np.concatenate([signs * (half - inset[i]) for i in range(3)])
    return _hull(points + np.asarray(center, dtype=float))


def _ring_points(radius: float | tuple[float, float], angles: np.ndarray) -> np.ndarray:
    rx, ry = (radius, radius) if isinstance(radius, (int, float)) else radius
    return np.stack([rx * np.cos(angles), ry * np.sin(angles)], axis=1)


def frustum(
    r_bottom: float | tuple[float, float],
    r_top: float | tuple[float, float],
    height: float,
    center: Vec3 = (0.0, 0.0, 0.0),
    axis: str = "z",
    sections: int = 24,
) -> trimesh.Trimesh:
    """Truncated cone (cm) along ``axis``, centred at ``center``.

    A radius may be a pair (rx, ry) for an elliptical cross-section; the pair
    refers to the two axes that follow ``axis`` cyclically.
    """
    angles = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    bottom = _ring_points(r_bottom, angles)
    top = _ring_points(r_top, angles)
    pts = np.concatenate(
        [
            np.column_stack([bottom, np.full(sections, -height / 2.0)]),
            np.column_stack([top, np.full(sections, height / 2.0)]),
        ]
    )
    return _hull(_axis_frame(pts, axis) + np.asarray(center, dtype=float))


def cylinder(
    radius: float | tuple[float, float],
    height: float,
    center: Vec3 = (0.0, 0.0, 0.0),
    axis: str = "z",
    sections: int = 24,
) -> trimesh.Trimesh:
    """Cylinder (cm) along ``axis``; ``sections=6`` gives a hexagonal prism."""
    return frustum(radius, radius, height, center, axis, sections)


def ellipsoid(radii: Vec3, center: Vec3 = (0.0, 0.0, 0.0), lower_half: bool = False) -> trimesh.Trimesh:
    """Ellipsoid with semi-axes ``radii`` (cm); ``lower_half`` keeps z <= 0 (a bowl)."""
    pts = trimesh.creation.icosphere(subdivisions=2).vertices * np.asarray(radii, dtype=float)
    if lower_half:
        pts = pts[pts[:, 2] <= 1e-9]
    return _hull(pts + np.asarray(center, dtype=float))


def ring(
    r_inner: float,
    r_outer: float,
    height: float,
    segments: int = 8,
    center: Vec3 = (0.0, 0.0, 0.0),
    axis: str = "z",
    samples: int = 3,
) -> Parts:
    """Annulus (cm) as ``segments`` convex wedges, so the hole stays open.

    Each wedge spans a little more than its share of the circle; the overlap
    keeps neighbouring wedges from sharing exact faces, which would make the
    concatenated visual mesh non-manifold.
    """
    step = 2.0 * np.pi / segments
    overlap = 0.02 * step
    parts: Parts = []
    for k in range(segments):
        angles = np.linspace(k * step - overlap, (k + 1) * step + overlap, samples + 1)
        inner = _ring_points(r_inner, angles)
        outer = _ring_points(r_outer, angles)
        flat = np.concatenate([inner, outer])
        pts = np.concatenate(
            [
                np.column_stack([flat, np.full(len(flat), -height / 2.0)]),
                np.column_stack([flat, np.full(len(flat), height / 2.0)]),
            ]
        )
        parts.append(_hull(_axis_frame(pts, axis) + np.asarray(center, dtype=float)))
    return parts


def rotated_z(mesh: trimesh.Trimesh, degrees: float, pivot_cm: Vec3 = (0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    """Copy of ``mesh`` rotated about the z axis through ``pivot_cm`` (cm)."""
    pivot = np.asarray(pivot_cm, dtype=float) * CM
    rot = trimesh.transformations.rotation_matrix(np.radians(degrees), [0, 0, 1], pivot)
    out = mesh.copy()
    out.apply_transform(rot)
    return out


# --------------------------------------------------------------------------
# The 40 objects. Dimensions in cm; masses in kg.
# --------------------------------------------------------------------------


def _avery_binder() -> Parts:
    return [box((26.0, 23.5, 4.0), chamfer=0.4)]


def _balloons() -> Parts:
    return [ellipsoid((8.0, 6.0, 2.5))]


def _band_aid_tape() -> Parts:
    return ring(1.3, 2.6, 2.5, segments=8)


def _bath_sponge() -> Parts:
    return [box((13.0, 9.0, 5.0), chamfer=1.5)]


def _black_fashion_gloves() -> Parts:
    palm = box((10.0, 9.0, 2.2), center=(5.0, 0.0, 0.0), chamfer=0.5)
    fingers = box((9.5, 8.0, 1.6), center=(14.5, 0.3, 0.0), chamfer=0.4)
    thumb = rotated_z(box((6.0, 2.4, 1.6), center=(7.0, 5.2, 0.0), chamfer=0.3), 20.0, (4.0, 4.5, 0.0))
    return [palm, fingers, thumb]


def _burts_bees_baby_wipes() -> Parts:
    pouch = box((18.5, 11.0, 5.5), chamfer=1.2)
    lid = box((8.0, 5.0, 0.8), center=(0.0, 0.0, 2.9), chamfer=0.2)
    return [pouch, lid]


def _colgate_toothbrush_4pk() -> Parts:
    card = box((23.0, 12.0, 0.6), center=(0.0, 0.0, -1.2))
    blister = box((20.0, 8.5, 2.4), center=(0.5, 0.0, 0.2), chamfer=0.5)
    return [card, blister]


def _composition_book() -> Parts:
    return [box((24.5, 19.0, 1.2))]


def _crayons() -> Parts:
    return [box((14.5, 9.0, 2.5), chamfer=0.15)]


def _duct_tape() -> Parts:
    return ring(3.7, 4.75, 4.8, segments=8)


def _epsom_salts() -> Parts:
    return [box((18.0, 12.0, 5.5), chamfer=1.5)]


def _expo_eraser() -> Parts:
    pad = box((13.0, 5.5, 1.5), center=(0.0, 0.0, -0.75))
    handle = box((11.0, 3.4, 2.2), center=(0.0, 0.0, 1.05), chamfer=0.6)
    return [pad, handle]


def _fiskars_scissors() -> Parts:
    # Closed blades taper towards +x; the two handle loops splay to -x.
    blade = _hull(
        np.array(
            [
                [0.0, -1.1, -0.35],
                [0.0, 1.1, -0.35],
                [0.0, -1.1, 0.35],
                [0.0, 1.1, 0.35],
                [12.5, -0.2, -0.2],
                [12.5, 0.2, -0.2],
                [12.5, -0.2, 0.2],
                [12.5, 0.2, 0.2],
            ]
        )
    )
    upper = rotated_z(box((7.0, 3.2, 1.3), center=(-3.4, 2.0, 0.0), chamfer=0.4), -12.0, (0.0, 0.0, 0.0))
    lower = rotated_z(box((7.0, 3.2, 1.3), center=(-3.4, -2.0, 0.0), chamfer=0.4), 12.0, (0.0, 0.0, 0.0))
    return [blade, upper, lower]


def _flashlight() -> Parts:
    body = cylinder(1.4, 11.0, center=(5.5, 0.0, 0.0), axis="x", sections=20)
    head = frustum(1.45, 2.2, 4.0, center=(12.9, 0.0, 0.0), axis="x", sections=20)
    return [body, head]


def _glue_sticks() -> Parts:
    return [
        cylinder(1.2, 10.5, center=(0.0, 1.18, 0.0), axis="x", sections=20),
        cylinder(1.2, 10.5, center=(0.3, -1.18, 0.0), axis="x", sections=20),
    ]


def _hand_weight() -> Parts:
    bar = cylinder(1.4, 9.0, axis="x", sections=16)
    left = cylinder(3.2, 3.5, center=(-5.75, 0.0, 0.0), axis="x", sections=6)
    right = cylinder(3.2, 3.5, center=(5.75, 0.0, 0.0), axis="x", sections=6)
    return [left, bar, right]


def _hanes_socks() -> Parts:
    return [box((22.0, 15.0, 3.5), chamfer=0.8)]


def _hinged_ruled_index_cards() -> Parts:
    case = box((14.0, 9.5, 4.0), chamfer=0.2)
    hinge = cylinder(0.45, 12.0, center=(0.0, 4.55, 1.6), axis="x", sections=12)
    return [case, hinge]


def _ice_cube_tray() -> Parts:
    length, width, height, wall = 25.0, 11.0, 3.5, 0.6
    floor_z = -height / 2.0 + wall / 2.0
    wall_h = height - wall + 0.05  # walls dip 0.5 mm into the floor slab
    wall_z = -height / 2.0 + wall + wall_h / 2.0 - 0.05
    parts = [
        box((length, width, wall), center=(0.0, 0.0, floor_z)),
        box((length, wall, wall_h), center=(0.0, (width - wall) / 2.0, wall_z)),
        box((length, wall, wall_h), center=(0.0, -(width - wall) / 2.0, wall_z)),
        box((wall, width - 2 * wall - 0.1, wall_h), center=((length - wall) / 2.0, 0.0, wall_z)),
        box((wall, width - 2 * wall - 0.1, wall_h), center=(-(length - wall) / 2.0, 0.0, wall_z)),
    ]
    divider_h = wall_h - 0.6
    divider_z = -height / 2.0 + wall + divider_h / 2.0 - 0.05
    parts.append(box((length - 2 * wall - 0.1, 0.5, divider_h), center=(0.0, 0.0, divider_z)))
    for x in (-6.0, 0.0, 6.0):
        parts.append(box((0.5, width - 2 * wall - 0.1, divider_h - 0.1), center=(x, 0.0, divider_z - 0.05)))
    return parts


def _irish_spring_soap() -> Parts:
    return [box((9.5, 6.2, 3.2), chamfer=0.9)]


def _laugh_out_loud_joke_book() -> Parts:
    return [box((19.0, 13.0, 1.3))]


def _marbles() -> Parts:
    return [ellipsoid((6.0, 5.0, 2.8))]


def _measuring_spoons() -> Parts:
    big_handle = box((10.0, 1.6, 0.6), center=(0.0, 0.0, 0.6))
    big_bowl = ellipsoid((2.6, 2.2, 1.3), center=(6.9, 0.0, 0.9), lower_half=True)
    small_handle = rotated_z(box((8.5, 1.4, 0.6), center=(0.75, 0.0, 0.05)), 22.0, (-4.5, 0.0, 0.0))
    small_bowl = rotated_z(ellipsoid((1.8, 1.5, 0.9), center=(6.5, 0.0, 0.35), lower_half=True), 22.0, (-4.5, 0.0, 0.0))
    return [big_handle, big_bowl, small_handle, small_bowl]


def _mesh_cup() -> Parts:
    base = cylinder(4.2, 0.6, center=(0.0, 0.0, 0.32), sections=24)
    wall = ring(4.05, 4.6, 10.0, segments=8, center=(0.0, 0.0, 5.0))
    return [base, *wall]


def _mouse_traps() -> Parts:
    board = box((10.0, 4.8, 1.0))
    spring = cylinder(0.45, 3.6, center=(0.5, 0.0, 0.9), axis="y", sections=12)
    hammer = box((3.8, 0.5, 0.5), center=(-1.8, 0.0, 0.72))
    return [board, spring, hammer]


def _pie_plates() -> Parts:
    return [frustum(9.5, 11.5, 2.5, sections=32)]


def _plastic_wine_glass() -> Parts:
    base = cylinder(3.6, 0.5, center=(0.0, 0.0, 0.25), sections=24)
    stem = cylinder(0.45, 7.6, center=(0.0, 0.0, 4.2), sections=12)
    cup_pts = ellipsoid((4.0, 4.0, 4.0), lower_half=True).vertices / CM
    rim = np.column_stack([_ring_points(3.6, np.linspace(0, 2 * np.pi, 24, endpoint=False)), np.full(24, 5.0)])
    bowl = _hull(np.concatenate([cup_pts, rim]) + np.array([0.0, 0.0, 11.9]))
    return [base, stem, bowl]


def _poland_spring_water() -> Parts:
    angles = np.linspace(0.0, 2.0 * np.pi, 20, endpoint=False)
    profile = [(-8.5, 3.3), (6.5, 3.3), (8.5, 2.4), (9.8, 1.4)]  # (x, radius) along the bottle
    pts = np.concatenate([np.column_stack([np.full(20, x), _ring_points(r, angles)]) for x, r in profile])
    bottle = _hull(pts)
    cap = cylinder(1.55, 1.8, center=(10.6, 0.0, 0.0), axis="x", sections=16)
    return [bottle, cap]


def _reynolds_wrap() -> Parts:
    return [box((25.5, 4.6, 4.6), chamfer=0.2)]


def _robots_dvd() -> Parts:
    return [box((19.0, 13.5, 1.5), chamfer=0.15)]


def _robots_everywhere() -> Parts:
    return [box((21.5, 18.5, 0.9))]


def _scotch_sponges() -> Parts:
    sponge = box((16.0, 11.0, 2.2), center=(0.0, 0.0, -0.4), chamfer=0.3)
    scour = box((15.6, 10.6, 0.8), center=(0.0, 0.0, 1.05))
    return [sponge, scour]


def _speed_stick() -> Parts:
    body = cylinder((2.8, 1.7), 10.5, center=(0.0, 0.0, 0.0), axis="x", sections=20)
    cap = cylinder((2.95, 1.85), 3.0, center=(6.7, 0.0, 0.0), axis="x", sections=20)
    return [body, cap]


def _table_cloth() -> Parts:
    return [box((25.0, 20.0, 2.0), chamfer=0.3)]


def _tennis_ball_container() -> Parts:
    can = cylinder(3.7, 22.0, axis="x", sections=24)
    lid = cylinder(3.95, 1.2, center=(11.55, 0.0, 0.0), axis="x", sections=24)
    return [can, lid]


def _ticonderoga_pencils() -> Parts:
    return [box((19.5, 6.5, 1.2))]


def _tissue_box() -> Parts:
    return [box((11.5, 11.5, 13.0), chamfer=0.2)]


def _toilet_brush() -> Parts:
    handle = cylinder(0.9, 18.0, center=(0.0, 0.0, 0.0), axis="x", sections=12)
    head = cylinder(3.0, 6.0, center=(11.9, 0.0, 0.0), axis="x", sections=20)
    return [handle, head]


def _white_facecloth() -> Parts:
    return [box((15.0, 14.0, 1.5), chamfer=0.4)]


def _windex() -> Parts:
    body = box((17.0, 10.0, 6.0), center=(8.5, 0.0, 0.0), chamfer=1.2)
    neck = cylinder(1.4, 2.6, center=(18.2, 0.0, 0.0), axis="x", sections=16)
    trigger = box((4.8, 6.0, 3.2), center=(21.8, 1.2, 0.0), chamfer=0.5)
    return [body, neck, trigger]


@dataclass(frozen=True)
class ObjectSpec:
    """How to build one object class.

    ``mass`` is in kg; ``build`` returns the convex parts in metres in the
    build frame (not yet centred on the centre of mass).
    """

    name: str
    mass: float
    kind: str
    build: Callable[[], Parts]


OBJECT_SPECS: tuple[ObjectSpec, ...] = (
    ObjectSpec("avery_binder", 0.40, "flat", _avery_binder),
    ObjectSpec("balloons", 0.05, "round", _balloons),
    ObjectSpec("band_aid_tape", 0.03, "nonconvex", _band_aid_tape),
    ObjectSpec("bath_sponge", 0.05, "boxy", _bath_sponge),
    ObjectSpec("black_fashion_gloves", 0.06, "flat", _black_fashion_gloves),
    ObjectSpec("burts_bees_baby_wipes", 0.30, "boxy", _burts_bees_baby_wipes),
    ObjectSpec("colgate_toothbrush_4pk", 0.12, "elongated", _colgate_toothbrush_4pk),
    ObjectSpec("composition_book", 0.32, "flat", _composition_book),
    ObjectSpec("crayons", 0.16, "boxy", _crayons),
    ObjectSpec("duct_tape", 0.25, "nonconvex", _duct_tape),
    ObjectSpec("epsom_salts", 0.45, "boxy", _epsom_salts),
    ObjectSpec("expo_eraser", 0.06, "nonconvex", _expo_eraser),
    ObjectSpec("fiskars_scissors", 0.09, "nonconvex", _fiskars_scissors),
    ObjectSpec("flashlight", 0.16, "elongated", _flashlight),
    ObjectSpec("glue_sticks", 0.09, "elongated", _glue_sticks),
    ObjectSpec("hand_weight", 0.45, "nonconvex", _hand_weight),
    ObjectSpec("hanes_socks", 0.18, "flat", _hanes_socks),
    ObjectSpec("hinged_ruled_index_cards", 0.20, "boxy", _hinged_ruled_index_cards),
    ObjectSpec("ice_cube_tray", 0.12, "nonconvex", _ice_cube_tray),
    ObjectSpec("irish_spring_soap", 0.11, "boxy", _irish_spring_soap),
    ObjectSpec("laugh_out_loud_joke_book", 0.18, "flat", _laugh_out_loud_joke_book),
    ObjectSpec("marbles", 0.35, "round", _marbles),
    ObjectSpec("measuring_spoons", 0.06, "nonconvex", _measuring_spoons),
    ObjectSpec("mesh_cup", 0.07, "nonconvex", _mesh_cup),
    ObjectSpec("mouse_traps", 0.05, "flat", _mouse_traps),
    ObjectSpec("pie_plates", 0.10, "flat", _pie_plates),
    ObjectSpec("plastic_wine_glass", 0.08, "nonconvex", _plastic_wine_glass),
    ObjectSpec("poland_spring_water", 0.53, "elongated", _poland_spring_water),
    ObjectSpec("reynolds_wrap", 0.30, "elongated", _reynolds_wrap),
    ObjectSpec("robots_dvd", 0.11, "flat", _robots_dvd),
    ObjectSpec("robots_everywhere", 0.25, "flat", _robots_everywhere),
    ObjectSpec("scotch_sponges", 0.06, "boxy", _scotch_sponges),
    ObjectSpec("speed_stick", 0.10, "elongated", _speed_stick),
    ObjectSpec("table_cloth", 0.30, "flat", _table_cloth),
    ObjectSpec("tennis_ball_container", 0.21, "round", _tennis_ball_container),
    ObjectSpec("ticonderoga_pencils", 0.12, "elongated", _ticonderoga_pencils),
    ObjectSpec("tissue_box", 0.16, "boxy", _tissue_box),
    ObjectSpec("toilet_brush", 0.11, "nonconvex", _toilet_brush),
    ObjectSpec("white_facecloth", 0.06, "flat", _white_facecloth),
    ObjectSpec("windex", 0.65, "nonconvex", _windex),
)

if tuple(spec.name for spec in OBJECT_SPECS) != ARC2017_NAMES:  # guards the class-id order
    raise RuntimeError("OBJECT_SPECS must list the ARC2017 items in ARC2017_NAMES order")


def spec_by_name(names: Sequence[str] | None = None) -> list[tuple[int, ObjectSpec]]:
    """(class_id, spec) pairs for ``names`` (all when None), in class-id order.

    Unknown names raise :class:`pilepick.core.errors.UnknownNameError`.
    """
    index = {spec.name: i + 1 for i, spec in enumerate(OBJECT_SPECS)}
    if names is None:
        return [(i + 1, spec) for i, spec in enumerate(OBJECT_SPECS)]
    for name in names:
        if name not in index:
            raise UnknownNameError(_unknown_name_message(name, ARC2017_NAMES))
    ids = sorted({index[name] for name in names})
    return [(i, OBJECT_SPECS[i - 1]) for i in ids]
