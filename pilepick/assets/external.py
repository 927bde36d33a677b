"""External object sets in the obj2mjcf layout (scanned YCB, Google Scanned Objects, your own meshes).

Layout: one subfolder per object; in it a textured visual ``*.obj`` (searched recursively),
optional ``*collision*.obj`` convex parts, the texture named by the OBJ's MTL (``map_Kd``), and an
optional ``metadata.json`` (see :class:`ObjectMetadata`).

Frames and units: meshes are read in the OBJ file's own frame, times ``metadata.json``'s
``scale`` (default 1: the file is in metres). ``ObjectModel.com`` is the centre of mass in that
frame; ``inertia`` is about it, with the file's axes, kg m^2; masses are kg.

Fast collision: MuJoCo collides each collision mesh through its convex hull, and scanned meshes
have hulls of hundreds of vertices (the generated catalog's have 12-160), which makes piles 10-100x
slower. ``ObjectModel.max_hull_vertices`` (default :data:`DEFAULT_MAX_HULL_VERTICES`) caps every
collision hull through MuJoCo's ``maxhullvert`` when the scene is compiled; nothing is written to
the set's folder.
"""

from __future__ import annotations

import contextlib
import io
import math
import re
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pilepick.core.io import read_json
from pilepick.assets.catalog import Catalog, ObjectModel, Vec3
from pilepick.core.checks import IMAGE_SUFFIXES
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError

__all__ = ["DEFAULT_DENSITY", "DEFAULT_MAX_HULL_VERTICES", "METADATA_FILE", "ObjectMetadata", "load_external",
           "read_metadata"]

METADATA_FILE = "metadata.json"
#: kg/m^3 of the convex hull, for objects whose metadata gives neither mass nor density.
DEFAULT_DENSITY = 400.0
#: Vertices of each collision hull at most (MuJoCo ``maxhullvert``); the catalog's hulls have 12-160.
DEFAULT_MAX_HULL_VERTICES = 48

_PREFERRED_VISUAL_STEMS = ("visual", "textured", "model")
_DEFAULT_RGBA = (0.6, 0.6, 0.6, 1.0)
_MTLLIB = re.compile(r"^\s*mtllib\s+(.+?)\s*$", re.MULTILINE)


@dataclass(frozen=True)
class ObjectMetadata:
    """The optional ``metadata.json`` of one object folder; every key may be left out.

    Attributes:
        mass: kg; wins over ``density``.
        density: kg/m^3 of the visual mesh's convex hull (default: the loader's ``density``).
        friction: sliding friction coefficient of the collision parts (default: the scene's, 0.8).
        scale: factor from the OBJ file's units to metres (0.001 for millimetres; default 1).
        display_name: class name to use instead of the folder's name (no slashes).
    """

    mass: float | None = None
    density: float | None = None
    friction: float | None = None
    scale: float = 1.0
    display_name: str | None = None


_METADATA_KEYS = tuple(ObjectMetadata.__dataclass_fields__)


def read_metadata(folder: Path) -> ObjectMetadata:
    """``folder/metadata.json`` parsed and checked; defaults when the file is absent.

    Raises CorruptFileError naming the file and the key for bad JSON, unknown keys or bad values.
    """
    path = folder / METADATA_FILE
    if not path.is_file():
        return ObjectMetadata()
    data = read_json(path, f"metadata file {path}", dict, "a JSON object")
    unknown = sorted(set(data) - set(_METADATA_KEYS))
    if unknown:
        raise CorruptFileError(f"metadata file {path}: unknown keys {unknown}; expected some of {list(_METADATA_KEYS)}")
    units = {"mass": "kg", "density": "kg/m^3", "friction": "(a coefficient)", "scale": "(file units to metres)"}
    for key, unit in units.items():
        if key in data and not _is_positive_number(data[key]):
            raise CorruptFileError(f"metadata file {path}: {key!r} must be a positive number {unit}, got {data[key]!r}")
    name = data.get("display_name")
    if name is not None and (not isinstance(name, str) or not name.strip() or "/" in name or "\\" in name):
        raise CorruptFileError(f"metadata file {path}: 'display_name' must be a non-empty string without slashes, "
                               f"got {name!r}")
    return ObjectMetadata(**{k: (float(v) if k in units else v.strip()) for k, v in data.items()})


def load_external(folder: Path | str, *, density: float = DEFAULT_DENSITY, first_class_id: int = 1,
                  max_hull_vertices: int | None = DEFAULT_MAX_HULL_VERTICES) -> Catalog:
    """Load an external object set, one subfolder per object.

    Subfolders are sorted by name and numbered from ``first_class_id``. In each, the visual mesh
    is a ``*.obj`` without "collision" in its name (searched recursively; preferred: named like
    the folder, then ``visual``/``textured``/``model``, else the first by path). Collision parts
    are the ``*collision*.obj`` files; without any, the visual mesh is used (MuJoCo takes its
    convex hull), ``collision_is_hull`` is True and a UserWarning is emitted. The texture is the
    ``map_Kd`` of the OBJ's MTL, else the folder's only image, else None.

    Mass is ``metadata.json``'s ``mass``, else its ``density`` (or ``density`` here, kg/m^3)
    times the volume of the visual mesh's convex hull; one UserWarning lists the objects whose
    mass was guessed this way. The centre of mass and inertia come from the visual mesh when it
    is watertight, else from its convex hull, scaled to the mass.

    Args:
        folder: the set's folder.
        density: kg/m^3 for objects without a mass or density in their metadata.
        first_class_id: class id of the first object (0 is background).
        max_hull_vertices: cap on each collision hull's vertices (MuJoCo ``maxhullvert``, >= 4),
            or None for MuJoCo's full hulls.

    Raises:
        AssetFileError: a missing folder, a folder without object subfolders or without OBJ
            files, a texture or MTL the OBJ names that is missing.
        CorruptFileError: a mesh that cannot be read, bad metadata, two objects with one name.
        InvalidArgumentError: bad ``density``, ``first_class_id`` or ``max_hull_vertices``.
    """
    root = Path(folder)
    if not _is_positive_number(density):
        raise InvalidArgumentError(f"density must be a positive number of kg/m^3, got {density!r}")
    if isinstance(first_class_id, bool) or not isinstance(first_class_id, int) or first_class_id < 1:
        raise InvalidArgumentError(f"first_class_id must be an int >= 1 (0 is background), got {first_class_id!r}")
    if max_hull_vertices is not None and (isinstance(max_hull_vertices, bool) or not isinstance(max_hull_vertices, int)
                                          or max_hull_vertices < 4):
        raise InvalidArgumentError(f"max_hull_vertices must be None or an int >= 4, got {max_hull_vertices!r}")
    if not root.is_dir():
        raise AssetFileError(f"external object folder {root} does not exist or is not a folder")
    subfolders = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith((".", "__")))
    if not subfolders:
        raise AssetFileError(f"external object folder {root} has no object subfolders; expected one subfolder per "
                             "object holding its *.obj (the obj2mjcf layout), or a generated catalog's catalog.json")
    models, guessed = [], []
    for i, sub in enumerate(subfolders):  # a plain loop keeps warnings' stacklevel pointing at the caller
        model, mass_given = _load_object(sub, first_class_id + i, float(density), max_hull_vertices)
        models.append(model)
        if not mass_given:
            guessed.append(model.name)
    _check_unique_names(root, subfolders, models)
    if guessed:
        warnings.warn(
            f"external objects in {root} without a mass in their {METADATA_FILE}: {', '.join(guessed)}; their mass is "
            f"a guess from the convex hull's volume (scanned objects can be 2x off: give {{\"mass\": kg}})",
            UserWarning, stacklevel=2)
    return Catalog(models, root)


def _check_unique_names(root: Path, subfolders: list[Path], models: list[ObjectModel]) -> None:
    seen: dict[str, Path] = {}
    for sub, model in zip(subfolders, models):
        key = model.name.casefold()
        if key in seen:
            raise CorruptFileError(f"external object folder {root}: objects {seen[key].name!r} and {sub.name!r} have "
                                   f"the same name {model.name!r}; expected unique names (folder or display_name)")
        seen[key] = sub


def _vec3_of(values: Any) -> Vec3:
    x, y, z = (float(v) for v in values)
    return (x, y, z)


def _is_positive_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0.0


def _load_object(folder: Path, class_id: int, density: float,
                 max_hull_vertices: int | None) -> tuple[ObjectModel, bool]:
    """The object of one subfolder, and whether its metadata gave the mass."""
    import trimesh  # deferred: only external sets need mesh processing at load time

    meta = read_metadata(folder)
    visual_path = _pick_visual(folder)
    mesh = _load_mesh(visual_path)
    if meta.scale != 1.0:
        mesh.apply_scale(meta.scale)
    parts = sorted((p for p in folder.rglob("*.obj") if "collision" in p.name.lower()), key=_rel_key(folder))
    for part in parts:
        _load_mesh(part)
    try:
        hull = mesh.convex_hull
        hull_volume = float(hull.volume)
    except Exception as exc:  # qhull fails on flat or degenerate point sets
        raise CorruptFileError(f"mesh file {visual_path} has no usable convex hull ({exc})") from None
    if not hull_volume > 0.0:
        raise CorruptFileError(f"mesh file {visual_path} encloses no volume (flat or degenerate mesh)")
    mass = meta.mass if meta.mass is not None else (meta.density or density) * hull_volume
    body: trimesh.Trimesh = mesh if mesh.is_watertight and mesh.volume > 0.0 else hull
    inertia = np.diag(body.moment_inertia) * (mass / float(body.volume))
    size = _vec3_of(mesh.extents)
    if max(size) > 1.0 or max(size) < 0.005:
        warnings.warn(f"external object {folder.name!r} is {max(size):.4g} m across; meshes are read in metres "
                      f"(times {METADATA_FILE}'s 'scale'), check the units", UserWarning, stacklevel=3)
    if not parts:
        warnings.warn(f"external object {folder.name!r} has no collision parts (*collision*.obj); "
                      f"the convex hull of its visual mesh {visual_path.name} is used for collision",
                      UserWarning, stacklevel=3)
    texture, kd = _find_texture(visual_path, folder)
    model = ObjectModel(
        name=meta.display_name or folder.name, class_id=class_id, mass=float(mass), size=size,
        inertia=_vec3_of(inertia), visual_mesh=visual_path, texture=texture,
        collision_meshes=tuple(parts) if parts else (visual_path,), rgba=_external_rgba(texture, kd),
        collision_is_hull=not parts, com=_vec3_of(body.center_mass), kind="external",
        friction=meta.friction, scale=meta.scale, max_hull_vertices=max_hull_vertices)
    return model, meta.mass is not None


def _rel_key(folder: Path) -> Callable[[Path], tuple[int, str]]:
    """Sort key: shallower files first, then by relative path."""
    return lambda p: (len(p.relative_to(folder).parts), p.relative_to(folder).as_posix())


def _pick_visual(folder: Path) -> Path:
    objs = [p for p in folder.rglob("*") if p.is_file() and p.suffix.lower() == ".obj"]
    if not objs:
        raise AssetFileError(f"object folder {folder} has no OBJ files; expected a visual mesh *.obj "
                             "(and optional *collision*.obj parts) in it or below it")
    candidates = sorted((p for p in objs if "collision" not in p.name.lower()), key=_rel_key(folder))
    if not candidates:
        raise AssetFileError(f"object folder {folder} has no visual mesh (a *.obj without 'collision' in its name)")
    for stem in (folder.name, *_PREFERRED_VISUAL_STEMS):
        for path in candidates:
            if path.stem.lower() == stem.lower():
                return path
    return candidates[0]


def _load_mesh(path: Path):  # noqa: ANN202 - trimesh.Trimesh, imported lazily
    import trimesh

    try:
        data = path.read_bytes()
    except OSError as exc:
        raise AssetFileError(f"cannot read mesh file {path}: {exc}") from None
    if b"\x00" in data:
        raise CorruptFileError(f"mesh file {path} holds binary data; expected OBJ text")
    # Decoding here (bad bytes replaced) spares trimesh its charset guessing,
    # which needs an optional package, for OBJ files with non-UTF-8 comments.
    text = data.decode("utf-8", errors="replace").encode("utf-8")
    try:
        loaded = trimesh.load(io.BytesIO(text), file_type="obj", force="mesh", skip_materials=True)
    except Exception as exc:  # trimesh raises many types (ValueError, IndexError, import errors) on bad input
        raise CorruptFileError(f"cannot parse mesh file {path}: {type(exc).__name__}: {exc}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise CorruptFileError(f"mesh file {path} has no faces; expected a triangle mesh")
    if not np.isfinite(loaded.vertices).all():
        raise CorruptFileError(f"mesh file {path} has non-finite vertex coordinates")
    return loaded


def _find_texture(obj_path: Path, folder: Path) -> tuple[Path | None, tuple[float, float, float] | None]:
    """Texture image and diffuse colour (Kd) from the OBJ's MTL, else the folder's only image.

    Raises AssetFileError when the OBJ names an MTL, or the MTL a texture, that is not there.
    """
    kd: tuple[float, float, float] | None = None
    try:
        text = obj_path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        text = ""
    for match in _MTLLIB.finditer(text):
        mtl = obj_path.parent / match.group(1)
        if not mtl.is_file():
            raise AssetFileError(f"object folder {folder}: material file {mtl} named by {obj_path.name} is missing")
        image, kd = _parse_mtl(mtl, folder)
        if image is not None:
            return image, kd
    images = sorted(p for p in folder.rglob("*") if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    return (images[0] if len(images) == 1 else None), kd


def _parse_mtl(mtl: Path, folder: Path) -> tuple[Path | None, tuple[float, float, float] | None]:
    image: Path | None = None
    kd: tuple[float, float, float] | None = None
    for line in mtl.read_text(encoding="utf-8", errors="replace").splitlines():
        tokens = line.split()
        if not tokens:
            continue
        if tokens[0] == "map_Kd" and len(tokens) > 1 and image is None:
            image = mtl.parent / tokens[-1]  # options such as -s come before the file name
            if not image.is_file():
                raise AssetFileError(f"object folder {folder}: texture {image} named by {mtl.name} (map_Kd) is "
                                     "missing; expected the image next to the MTL")
        elif tokens[0] == "Kd" and len(tokens) >= 4 and kd is None:
            with contextlib.suppress(ValueError):
                kd = (float(tokens[1]), float(tokens[2]), float(tokens[3]))
    return image, kd


def _external_rgba(texture: Path | None, kd: tuple[float, float, float] | None) -> tuple[float, float, float, float]:
    if texture is not None:
        import cv2

        img = cv2.imread(str(texture), cv2.IMREAD_COLOR)
        if img is not None and img.size:
            b, g, r = (float(v) / 255.0 for v in img.reshape(-1, 3).mean(axis=0))
            return (round(r, 4), round(g, 4), round(b, 4), 1.0)
    if kd is not None:
        r, g, b = (min(max(round(v, 4), 0.0), 1.0) for v in kd)
        return (r, g, b, 1.0)
    return _DEFAULT_RGBA
