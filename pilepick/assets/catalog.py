"""Object models and the generated ARC2017 catalog (external sets: :mod:`pilepick.assets.external`).

Frames and units: every mesh is in metres, in the object frame. For the
generated catalog the object frame's origin is the centre of mass
(``ObjectModel.com`` is zero). For external sets (``load_external``) the
object frame is the OBJ file's own frame (times ``ObjectModel.scale``);
``com`` then gives the centre of mass in that frame and ``inertia`` is taken
about it, with the file's axes.
"""

from __future__ import annotations

import difflib
import math
import os
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, overload

import numpy as np

from pilepick.core.classes import class_fingerprint
from pilepick.core.io import read_json
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError, UnknownNameError

CATALOG_FILE = "catalog.json"
OBJECTS_DIR = "objects"
ASSETS_ENV_VAR = "PILEPICK_ASSETS"

Vec3 = tuple[float, float, float]

#: The 40 Amazon Robotics Challenge 2017 items in class-id order (id = index + 1; 0 is background).
ARC2017_NAMES: tuple[str, ...] = (
    "avery_binder",
    "balloons",
    "band_aid_tape",
    "bath_sponge",
    "black_fashion_gloves",
    "burts_bees_baby_wipes",
    "colgate_toothbrush_4pk",
    "composition_book",
    "crayons",
    "duct_tape",
    "epsom_salts",
    "expo_eraser",
    "fiskars_scissors",
    "flashlight",
    "glue_sticks",
    "hand_weight",
    "hanes_socks",
    "hinged_ruled_index_cards",
    "ice_cube_tray",
    "irish_spring_soap",
    "laugh_out_loud_joke_book",
    "marbles",
    "measuring_spoons",
    "mesh_cup",
    "mouse_traps",
    "pie_plates",
    "plastic_wine_glass",
    "poland_spring_water",
    "reynolds_wrap",
    "robots_dvd",
    "robots_everywhere",
    "scotch_sponges",
    "speed_stick",
    "table_cloth",
    "tennis_ball_container",
    "ticonderoga_pencils",
    "tissue_box",
    "toilet_brush",
    "white_facecloth",
    "windex",
)


@dataclass(frozen=True)
class ObjectModel:
    """One object class: meshes, texture and rigid-body properties.

    Attributes:
        name: class name (snake_case for the generated catalog).
        class_id: 1-based class id; 0 is background.
        mass: kg.
        size: extents (x, y, z) of the visual mesh in metres, object frame.
        inertia: diagonal (Ixx, Iyy, Izz) of the inertia tensor about the
            centre of mass, object-frame axes, kg m^2.
        visual_mesh: OBJ file in metres, object frame.
        texture: PNG/JPEG image mapped by the OBJ's UVs, or None (use rgba).
        collision_meshes: convex parts in the object frame; MuJoCo collides
            each through its convex hull.
        rgba: dominant colour, components in 0..1.
        collision_is_hull: True when the object had no collision parts and
            ``collision_meshes`` holds the visual mesh, whose hull is used.
        com: centre of mass in the object frame, metres (zeros for the
            generated catalog, whose origin is the centre of mass).
        kind: shape family ("flat", "elongated", "round", "boxy",
            "nonconvex"; "external" for external sets).
        friction: sliding friction coefficient of the collision parts, or
            None for the scene's (:class:`pilepick.sim.scene.PhysicsConfig`).
        scale: factor from the mesh files' units to metres (uniform); ``size``,
            ``com`` and ``inertia`` are already scaled.
        max_hull_vertices: cap on the vertices of each collision part's convex
            hull (MuJoCo ``maxhullvert``), or None for the full hull.
    """

    name: str
    class_id: int
    mass: float
    size: Vec3
    inertia: Vec3
    visual_mesh: Path
    texture: Path | None
    collision_meshes: tuple[Path, ...]
    rgba: tuple[float, float, float, float]
    collision_is_hull: bool = False
    com: Vec3 = (0.0, 0.0, 0.0)
    kind: str = "unknown"
    friction: float | None = None
    scale: float = 1.0
    max_hull_vertices: int | None = None

    @property
    def num_parts(self) -> int:
        """Number of collision meshes."""
        return len(self.collision_meshes)


class Catalog(Sequence[ObjectModel]):
    """Immutable sequence of :class:`ObjectModel`, ordered by class id.

    ``root`` is the folder the models were loaded from.
    """

    __slots__ = ("_models", "_by_name", "_by_id", "_root")

    def __init__(self, models: Iterable[ObjectModel], root: Path | str) -> None:
        ordered = tuple(sorted(models, key=lambda m: m.class_id))
        by_name: dict[str, ObjectModel] = {}
        by_id: dict[int, ObjectModel] = {}
        for model in ordered:
            if model.name in by_name:
                raise InvalidArgumentError(f"duplicate object name {model.name!r} in catalog")
            if model.class_id in by_id:
                raise InvalidArgumentError(
                    f"duplicate class id {model.class_id} ({by_id[model.class_id].name!r} and {model.name!r})"
                )
            if model.class_id < 1:
                raise InvalidArgumentError(
                    f"class id of {model.name!r} must be >= 1 (0 is background), got {model.class_id}"
                )
            by_name[model.name] = model
            by_id[model.class_id] = model
        self._models = ordered
        self._by_name = by_name
        self._by_id = by_id
        self._root = Path(root)

    @property
    def root(self) -> Path:
        """Folder the catalog was loaded from."""
        return self._root

    @property
    def names(self) -> tuple[str, ...]:
        """Class names in class-id order."""
        return tuple(m.name for m in self._models)

    @property
    def classes(self) -> dict[int, str]:
        """``{class id: name}``, in class-id order."""
        return {m.class_id: m.name for m in self._models}

    @property
    def fingerprint(self) -> str:
        """:func:`~pilepick.core.classes.class_fingerprint` of :attr:`classes`: the same for two
        catalogs whose ids name the same objects."""
        return class_fingerprint(self.classes)

    def __len__(self) -> int:
        return len(self._models)

    def __iter__(self) -> Iterator[ObjectModel]:
        return iter(self._models)

    @overload
    def __getitem__(self, index: int) -> ObjectModel: ...

    @overload
    def __getitem__(self, index: slice) -> tuple[ObjectModel, ...]: ...

    def __getitem__(self, index: int | slice) -> ObjectModel | tuple[ObjectModel, ...]:
        """Model at position ``index`` (not class id; see :meth:`by_class_id`)."""
        if isinstance(index, slice):
            return self._models[index]
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise TypeError(f"catalog index must be an int position, got {type(index).__name__}; use get(name)")
        return self._models[int(index)]

    def __contains__(self, item: object) -> bool:
        if isinstance(item, str):
            return item in self._by_name
        return item in self._models

    def __repr__(self) -> str:
        return f"Catalog({len(self)} objects from {str(self._root)!r})"

    def get(self, name: str) -> ObjectModel:
        """Model named ``name``; raises UnknownNameError listing close or valid names."""
        try:
            return self._by_name[name]
        except (KeyError, TypeError):
            raise UnknownNameError(_unknown_name_message(name, self.names)) from None

    def by_class_id(self, class_id: int) -> ObjectModel:
        """Model with class id ``class_id``; raises UnknownNameError if absent."""
        if isinstance(class_id, bool) or not isinstance(class_id, (int, np.integer)):
            raise InvalidArgumentError(f"class id must be an int, got {class_id!r}")
        try:
            return self._by_id[int(class_id)]
        except KeyError:
            ids = sorted(self._by_id)
            span = f"{ids[0]}..{ids[-1]}" if ids else "none"
            raise UnknownNameError(f"unknown class id {class_id}; catalog has ids {span}") from None

    def subset(self, names: Iterable[str]) -> Catalog:
        """Catalog of the named models only, keeping their class ids."""
        wanted = list(names)
        if len(set(wanted)) != len(wanted):
            dupes = sorted({n for n in wanted if wanted.count(n) > 1})
            raise InvalidArgumentError(f"subset names must be unique, got duplicates {dupes}")
        return Catalog([self.get(n) for n in wanted], self._root)


def _unknown_name_message(name: object, valid: Sequence[str]) -> str:
    close = difflib.get_close_matches(str(name), valid, n=3, cutoff=0.6)
    if close:
        return f"unknown object name {name!r}; did you mean {', '.join(map(repr, close))}?"
    return f"unknown object name {name!r}; valid names: {', '.join(valid)}"


# --------------------------------------------------------------------------
# Generated catalog: <root>/objects/catalog.json
# --------------------------------------------------------------------------


def default_assets_dir() -> Path:
    """The assets folder: ``$PILEPICK_ASSETS`` if set, else ``<repo>/assets``."""
    env = os.environ.get(ASSETS_ENV_VAR)
    if env:
        return Path(env).expanduser()
    return Path(__file__).resolve().parents[2] / "assets"


def _find_catalog_file(root: Path) -> Path:
    for candidate in (root / OBJECTS_DIR / CATALOG_FILE, root / CATALOG_FILE):
        if candidate.is_file():
            return candidate
    if not root.exists():
        raise AssetFileError(f"assets folder {root} does not exist; expected it to hold {OBJECTS_DIR}/{CATALOG_FILE}")
    raise AssetFileError(
        f"no catalog file in {root}: expected {root / OBJECTS_DIR / CATALOG_FILE} or {root / CATALOG_FILE}"
        " (run `python -m pilepick.assets generate`)"
    )


def load_catalog(root: Path | str | None = None) -> Catalog:
    """Load the generated catalog.

    ``root`` is the assets folder (reads ``<root>/objects/catalog.json``) or the
    objects folder itself (reads ``<root>/catalog.json``); None means
    :func:`default_assets_dir`. Raises AssetFileError naming a missing file and
    CorruptFileError naming the file and the problem when the JSON is broken.
    """
    path = _find_catalog_file(Path(root) if root is not None else default_assets_dir())
    entries = read_json(path, f"catalog file {path}", list, "a JSON list of objects")
    models = [_parse_entry(entry, i, path) for i, entry in enumerate(entries)]
    try:
        return Catalog(models, path.parent)
    except InvalidArgumentError as exc:
        raise CorruptFileError(f"catalog file {path}: {exc}") from None


class _EntryError(Exception):
    pass


def _parse_entry(entry: Any, index: int, path: Path) -> ObjectModel:
    label = f"entry {index}"
    try:
        if not isinstance(entry, dict):
            raise _EntryError(f"expected an object, got {type(entry).__name__}")
        name = entry.get("name")
        if not isinstance(name, str) or not name or "/" in name or "\\" in name:
            raise _EntryError(f"'name' must be a non-empty string without slashes, got {name!r}")
        label = f"entry {index} ({name!r})"
        class_id = entry.get("class_id")
        if isinstance(class_id, bool) or not isinstance(class_id, int) or class_id < 1:
            raise _EntryError(f"'class_id' must be an int >= 1, got {class_id!r}")
        mass = _positive(entry, "mass")
        size = _vec3_of(_vec(entry, "size", 3, positive=True))
        inertia = _vec3_of(_vec(entry, "inertia", 3, positive=True))
        com = _vec3_of(_vec(entry, "com", 3, default=(0.0, 0.0, 0.0)))
        r, g, b, a = _vec(entry, "rgba", 4, default=(0.5, 0.5, 0.5, 1.0))
        kind = entry.get("kind", "unknown")
        if not isinstance(kind, str):
            raise _EntryError(f"'kind' must be a string, got {kind!r}")
        folder = path.parent / name
        visual = _existing(folder, _str_field(entry, "visual", "visual.obj"))
        texture_name = entry.get("texture", "texture.png")
        texture = None if texture_name is None else _existing(folder, _str_field(entry, "texture", "texture.png"))
        parts = _collision_files(entry)
        collision = tuple(_existing(folder, p) for p in parts)
    except _EntryError as exc:
        raise CorruptFileError(f"catalog file {path}: {label}: {exc}") from None
    return ObjectModel(
        name=name,
        class_id=class_id,
        mass=mass,
        size=size,
        inertia=inertia,
        visual_mesh=visual,
        texture=texture,
        collision_meshes=collision if collision else (visual,),
        rgba=(r, g, b, a),
        collision_is_hull=not collision,
        com=com,
        kind=kind,
    )


def _str_field(entry: dict[str, Any], key: str, default: str) -> str:
    value = entry.get(key, default)
    if not isinstance(value, str) or not value:
        raise _EntryError(f"{key!r} must be a file name, got {value!r}")
    return value


def _collision_files(entry: dict[str, Any]) -> list[str]:
    if "collision" in entry:
        parts = entry["collision"]
        if not isinstance(parts, list) or not all(isinstance(p, str) and p for p in parts):
            raise _EntryError(f"'collision' must be a list of file names, got {parts!r}")
        return parts
    num = entry.get("num_parts", 0)
    if isinstance(num, bool) or not isinstance(num, int) or num < 0:
        raise _EntryError(f"'num_parts' must be an int >= 0, got {num!r}")
    return [f"collision_{k:02d}.obj" for k in range(num)]


def _existing(folder: Path, name: str) -> Path:
    path = folder / name
    if not path.is_file():
        raise AssetFileError(f"missing asset file {path} (listed in {folder.parent / CATALOG_FILE})")
    return path


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _EntryError(f"{key!r} must be a finite number, got {value!r}")
    return float(value)


def _positive(entry: dict[str, Any], key: str) -> float:
    if key not in entry:
        raise _EntryError(f"missing field {key!r}")
    value = _number(entry[key], key)
    if value <= 0.0:
        raise _EntryError(f"{key!r} must be > 0, got {value!r}")
    return value


def _vec(
    entry: dict[str, Any],
    key: str,
    n: int,
    *,
    positive: bool = False,
    default: tuple[float, ...] | None = None,
) -> tuple[float, ...]:
    if key not in entry:
        if default is None:
            raise _EntryError(f"missing field {key!r}")
        return default
    value = entry[key]
    if not isinstance(value, list) or len(value) != n:
        raise _EntryError(f"{key!r} must be a list of {n} numbers, got {value!r}")
    out = tuple(_number(v, key) for v in value)
    if positive and any(v <= 0.0 for v in out):
        raise _EntryError(f"{key!r} must be all > 0, got {value!r}")
    return out


def _vec3_of(values: Iterable[float]) -> Vec3:
    x, y, z = (float(v) for v in values)
    return (x, y, z)
