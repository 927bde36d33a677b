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
collision hull through MuJoCo's ``maxhullvert`` when the scene is compiled.

Fast compiles: a pile compiles a scene, and MuJoCo decodes every texture and computes every hull
anew each time. Textures larger than ``max_texture_size`` (default
:data:`~pilepick.assets.derived.DEFAULT_MAX_TEXTURE_SIZE`) and the hulls of collision meshes of
more than :data:`~pilepick.assets.derived.HULL_CACHE_MIN_VERTICES` vertices are made once and
kept in the cache (:mod:`pilepick.assets.cache`, keyed by the files' contents); the
``ObjectModel`` then names the cached files. So is the geometry (volume, centre of mass,
inertia, extents) of visual meshes over 256 KB, so that loading a set of scans again takes
neither trimesh nor a parse of its meshes. Nothing is written to the set's folder.

Light memory: MuJoCo keeps each visual mesh's faces, normals and ray-casting tree in the model
and again in its asset cache, and OpenGL one more copy. Visual meshes of more than
``max_visual_faces`` triangles (default :data:`~pilepick.assets.derived.DEFAULT_MAX_VISUAL_FACES`)
are simplified once into the cache too; collision shapes, mass and inertia still come from the
files as they are.

Metadata values must lie in physical ranges (:data:`METADATA_RANGES`).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import sys
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pilepick.assets.cache import cached_file, content_hash
from pilepick.assets.catalog import Catalog, ObjectModel, Vec3
from pilepick.assets.derived import (DEFAULT_MAX_TEXTURE_SIZE, DEFAULT_MAX_VISUAL_FACES, HULL_CACHE_MIN_VERTICES,
                                     cached_hull, capped_texture, check_caps, simplified_mesh)
from pilepick.core.checks import IMAGE_SUFFIXES
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError
from pilepick.core.io import read_json

__all__ = ["DEFAULT_DENSITY", "DEFAULT_MAX_HULL_VERTICES", "METADATA_FILE", "METADATA_RANGES", "ObjectMetadata",
           "ObjectSetWarning", "load_external", "read_metadata"]

METADATA_FILE = "metadata.json"
#: kg/m^3 of the convex hull, for objects whose metadata gives neither mass nor density.
DEFAULT_DENSITY = 400.0
#: Vertices of each collision hull at most (MuJoCo ``maxhullvert``); the catalog's hulls have 12-160.
DEFAULT_MAX_HULL_VERTICES = 48

#: Physical range (low, high, unit) of each numeric ``metadata.json`` value, bounds included: from a
#: paper clip to a full tote, from aerogel-like foam to osmium, from PTFE to rubber, and from
#: micrometre to decametre file units.
METADATA_RANGES: dict[str, tuple[float, float, str]] = {
    "mass": (1e-4, 50.0, "kg"),
    "density": (10.0, 25_000.0, "kg/m^3"),
    "friction": (0.01, 3.0, "(a sliding friction coefficient)"),
    "scale": (1e-6, 10.0, "(file units to metres)"),
}

_PREFERRED_VISUAL_STEMS = ("visual", "textured", "model")
# Visual meshes larger than this (about 3k faces) have their geometry cached (see _visual_geometry).
_GEOMETRY_CACHE_MIN_BYTES = 256 * 1024
_PACKAGE_DIR = str(Path(__file__).resolve().parents[1]) + os.sep
_DEFAULT_RGBA = (0.6, 0.6, 0.6, 1.0)
_MTLLIB = re.compile(r"^\s*mtllib\s+(.+?)\s*$", re.MULTILINE)
# Text that may spell a non-finite coordinate: nan, inf(inity), or an exponent of 3+ digits (a
# plain search: anchoring it to vertex lines makes it 50x slower on a 16k-face scan).
_SUSPECT_VERTEX = re.compile(r"nan|inf|e\+?\d{3}", re.IGNORECASE)


class ObjectSetWarning(UserWarning):
    """What :func:`load_external` warns about a set (objects without collision parts, masses
    guessed, odd sizes). Processes that load a set their parent has loaded already (benchmark
    workers) ignore it, so that a run warns once."""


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
    for key, (low, high, unit) in METADATA_RANGES.items():
        if key not in data:
            continue
        value = data[key]
        if not _is_positive_number(value):
            raise CorruptFileError(f"metadata file {path}: {key!r} must be a positive number {unit}, got {value!r}")
        if not low <= value <= high:
            raise CorruptFileError(f"metadata file {path}: {key!r} {value!r} is outside the physical range "
                                   f"[{low:g}, {high:g}] {unit}")
    name = data.get("display_name")
    if name is not None and (not isinstance(name, str) or not name.strip() or "/" in name or "\\" in name):
        raise CorruptFileError(f"metadata file {path}: 'display_name' must be a non-empty string without slashes, "
                               f"got {name!r}")
    return ObjectMetadata(**{k: (float(v) if k in METADATA_RANGES else v.strip()) for k, v in data.items()})


def load_external(folder: Path | str, *, density: float = DEFAULT_DENSITY, first_class_id: int = 1,
                  max_hull_vertices: int | None = DEFAULT_MAX_HULL_VERTICES,
                  max_texture_size: int | None = DEFAULT_MAX_TEXTURE_SIZE,
                  max_visual_faces: int | None = DEFAULT_MAX_VISUAL_FACES) -> Catalog:
    """Load an external object set, one subfolder per object.

    Subfolders are sorted by name and numbered from ``first_class_id``. In each, the visual mesh
    is a ``*.obj`` without "collision" in its name (searched recursively; preferred: named like
    the folder, then ``visual``/``textured``/``model``, else the first by path). Collision parts
    are the ``*collision*.obj`` files; without any, the visual mesh is used (MuJoCo takes its
    convex hull) and ``collision_is_hull`` is True. The texture is the ``map_Kd`` of the OBJ's
    MTL, else the folder's only image, else None.

    Mass is ``metadata.json``'s ``mass``, else its ``density`` (or ``density`` here, kg/m^3)
    times the volume of the visual mesh's convex hull. The centre of mass and inertia come from
    the visual mesh when it is watertight, else from its convex hull, scaled to the mass.

    Warnings: one :class:`ObjectSetWarning` (a UserWarning) per kind for the whole set, pointing
    at the caller's line: the objects without collision parts, those whose mass was guessed, those
    whose size suggests wrong units.

    Args:
        folder: the set's folder.
        density: kg/m^3 for objects without a mass or density in their metadata.
        first_class_id: class id of the first object (0 is background).
        max_hull_vertices: cap on each collision hull's vertices (MuJoCo ``maxhullvert``, >= 4),
            or None for MuJoCo's full hulls.
        max_texture_size: longest side, pixels (>= 1), of the textures the scene uses: a larger
            texture is resampled once (area averaging, aspect ratio kept) into the cache
            (:mod:`pilepick.assets.cache`) and ``ObjectModel.texture`` names the cached PNG.
            Default :data:`~pilepick.assets.derived.DEFAULT_MAX_TEXTURE_SIZE` (1024), measured
            with ``benchmarks/objects.py``: piles of 4096 x 4096 scans build in 1.6x a catalog
            pile's time at 1024, against 10.8x uncapped. None keeps every texture's size.
        max_visual_faces: triangles (>= 4) of each visual mesh at most: a larger one is simplified
            once into the cache (:func:`~pilepick.assets.derived.simplified_mesh`: quadric edge
            collapses keeping texture seams and borders) and ``ObjectModel.visual_mesh`` names the
            cached OBJ; collision, mass and inertia still come from the file itself. Default
            :data:`~pilepick.assets.derived.DEFAULT_MAX_VISUAL_FACES`, measured with
            ``benchmarks/objects.py``. None keeps every mesh.

    Raises:
        AssetFileError: a missing folder, a folder without object subfolders or without OBJ
            files, a texture or MTL the OBJ names that is missing.
        CorruptFileError: a mesh that cannot be read or is degenerate, bad or out-of-range
            metadata (:data:`METADATA_RANGES`), an unreadable texture, two objects with one name.
        InvalidArgumentError: bad ``density``, ``first_class_id``, ``max_hull_vertices``,
            ``max_texture_size`` or ``max_visual_faces``; a cache folder that cannot be written.
    """
    root = Path(folder)
    low, high, _ = METADATA_RANGES["density"]
    if not _is_positive_number(density) or not low <= density <= high:
        raise InvalidArgumentError(f"density must be a number of kg/m^3 in [{low:g}, {high:g}], got {density!r}")
    if isinstance(first_class_id, bool) or not isinstance(first_class_id, int) or first_class_id < 1:
        raise InvalidArgumentError(f"first_class_id must be an int >= 1 (0 is background), got {first_class_id!r}")
    if max_hull_vertices is not None and (isinstance(max_hull_vertices, bool) or not isinstance(max_hull_vertices, int)
                                          or max_hull_vertices < 4):
        raise InvalidArgumentError(f"max_hull_vertices must be None or an int >= 4, got {max_hull_vertices!r}")
    check_caps(max_texture_size, max_visual_faces)
    if not root.is_dir():
        raise AssetFileError(f"external object folder {root} does not exist or is not a folder")
    subfolders = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith((".", "__")))
    if not subfolders:
        raise AssetFileError(f"external object folder {root} has no object subfolders; expected one subfolder per "
                             "object holding its *.obj (the obj2mjcf layout), or a generated catalog's catalog.json")
    options = _Options(float(density), max_hull_vertices, max_texture_size, max_visual_faces)
    loaded = [_load_object(sub, first_class_id + i, options) for i, sub in enumerate(subfolders)]
    models = [item.model for item in loaded]
    _check_unique_names(root, subfolders, models)
    _warn_about(root, loaded, max_hull_vertices)
    return Catalog(models, root)


@dataclass(frozen=True)
class _Options:
    density: float
    max_hull_vertices: int | None
    max_texture_size: int | None
    max_visual_faces: int | None


@dataclass(frozen=True)
class _Loaded:
    """One object and what the set's warnings say about it."""

    model: ObjectModel
    mass_given: bool
    has_parts: bool
    across: float  # metres, the largest extent


def _warn_about(root: Path, loaded: list[_Loaded], max_hull_vertices: int | None) -> None:
    """At most one :class:`ObjectSetWarning` of each kind for the whole set."""
    no_parts = [item.model.name for item in loaded if not item.has_parts]
    if no_parts:
        cap = "full hulls" if max_hull_vertices is None else f"at most {max_hull_vertices} vertices"
        _warn_user(f"external objects in {root}: {', '.join(no_parts)} have no collision parts (*collision*.obj); "
                   f"the convex hull of each one's visual mesh is used for collision ({cap})")
    guessed = [item.model.name for item in loaded if not item.mass_given]
    if guessed:
        _warn_user(f"external objects in {root} without a mass in their {METADATA_FILE}: {', '.join(guessed)}; their "
                   f"mass is a guess from the convex hull's volume (scanned objects can be 2x off: give "
                   f"{{\"mass\": kg}})")
    odd = [f"{item.model.name} ({item.across:.4g} m)" for item in loaded if not 0.005 <= item.across <= 1.0]
    if odd:
        _warn_user(f"external objects in {root} are not 5 mm to 1 m across: {', '.join(odd)}; meshes are read in "
                   f"metres (times {METADATA_FILE}'s 'scale'), check the units")


def _warn_user(message: str) -> None:
    """An :class:`ObjectSetWarning` attributed to the first caller outside pilepick and gymnasium (whose
    ``gymnasium.make`` builds the env): the user's line.

    Python shows a warning once per line that it is attributed to, so loading one set again
    (in a loop, or through the env and the pile) warns once.
    """
    skipped = (_PACKAGE_DIR, *_library_dirs("gymnasium"))
    frame, level = sys._getframe(0), 1
    while frame is not None and frame.f_code.co_filename.startswith(skipped):
        frame, level = frame.f_back, level + 1
    warnings.warn(message, ObjectSetWarning, stacklevel=level)


def _library_dirs(name: str) -> tuple[str, ...]:
    """The folder of an installed package ``name`` (with a trailing separator), if it is imported."""
    module = sys.modules.get(name)
    location = getattr(module, "__file__", None)
    return (str(Path(location).resolve().parent) + os.sep,) if location else ()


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


def _load_object(folder: Path, class_id: int, options: _Options) -> _Loaded:
    """The object of one subfolder, with its collision hull, texture and visual mesh swapped for cached
    ones when heavy."""
    meta = read_metadata(folder)
    visual_path = _pick_visual(folder)
    geometry = _visual_geometry(visual_path, meta.scale)
    parts = sorted((p for p in folder.rglob("*.obj") if "collision" in p.name.lower()), key=_rel_key(folder))
    collision = [_collision_mesh(part, len(_load_mesh(part).vertices), options) for part in parts]
    if not parts:
        collision = [_collision_mesh(visual_path, geometry.vertices, options)]
    mass = meta.mass if meta.mass is not None else (meta.density or options.density) * geometry.hull_volume
    inertia = np.array(geometry.body_inertia) * (mass / geometry.body_volume)
    texture, kd = _find_texture(visual_path, folder)
    if texture is not None:
        texture = capped_texture(texture, options.max_texture_size)
    model = ObjectModel(
        name=meta.display_name or folder.name, class_id=class_id, mass=float(mass), size=geometry.extents,
        inertia=_vec3_of(inertia), visual_mesh=simplified_mesh(visual_path, options.max_visual_faces),
        texture=texture,
        collision_meshes=tuple(collision), rgba=_external_rgba(texture, kd),
        collision_is_hull=not parts, com=geometry.body_com, kind="external",
        friction=meta.friction, scale=meta.scale, max_hull_vertices=options.max_hull_vertices)
    return _Loaded(model, meta.mass is not None, bool(parts), max(geometry.extents))


@dataclass(frozen=True)
class _Geometry:
    """What the loader needs of a visual mesh, scaled to metres (mesh frame).

    ``body_*`` are of the visual mesh when it is watertight, else of its convex hull; the inertia
    is ``diag(moment_inertia)`` at unit density (kg m^2 per kg/m^3), so ``body_inertia * mass /
    body_volume`` is the object's.
    """

    vertices: int
    extents: Vec3
    hull_volume: float  # m^3
    body_volume: float  # m^3
    body_com: Vec3
    body_inertia: Vec3


def _visual_geometry(path: Path, scale: float) -> _Geometry:
    """The geometry of a visual mesh; a large one's is computed once and kept in the cache (keyed by
    its bytes and ``scale``), so loading a set of scans again needs neither trimesh nor a parse."""
    if path.stat().st_size <= _GEOMETRY_CACHE_MIN_BYTES:
        return _compute_geometry(path, scale)
    entry = cached_file("geometry", f"{content_hash(path)}-{scale!r}.json",
                        lambda: json.dumps(asdict(_compute_geometry(path, scale))).encode())
    data = read_json(entry, f"cache file {entry}", dict, "a JSON object")
    try:
        return _Geometry(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in data.items()})
    except TypeError:
        raise CorruptFileError(f"cache file {entry} is not a mesh's geometry; delete it (it is made again)") from None


def _compute_geometry(path: Path, scale: float) -> _Geometry:
    mesh = _load_mesh(path)
    if scale != 1.0:
        mesh.apply_scale(scale)
    with np.errstate(all="ignore"):  # trimesh divides by a zero volume before we can refuse it
        hull_volume, body = _hull_volume_and_body(mesh, path)
        return _Geometry(vertices=len(mesh.vertices), extents=_vec3_of(mesh.extents), hull_volume=hull_volume,
                         body_volume=float(body.volume), body_com=_vec3_of(body.center_mass),
                         body_inertia=_vec3_of(np.diag(body.moment_inertia)))


def _hull_volume_and_body(mesh, path: Path):  # noqa: ANN001, ANN202 - trimesh
    """(volume of the convex hull in m^3, the mesh whose inertia is used: the visual one when
    watertight, else its hull)."""
    try:
        hull = mesh.convex_hull
        hull_volume = float(hull.volume)
    except Exception as exc:  # qhull fails on flat or degenerate point sets, with a multi-line report
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CorruptFileError(f"mesh file {path} has no usable convex hull (flat, or fewer than 4 distinct "
                               f"vertices): {reason}") from None
    if not hull_volume > 0.0:
        raise CorruptFileError(f"mesh file {path} encloses no volume (flat or degenerate mesh)")
    return hull_volume, (mesh if mesh.is_watertight and mesh.volume > 0.0 else hull)


def _collision_mesh(path: Path, num_vertices: int, options: _Options) -> Path:
    """``path``, or the cached hull of it when MuJoCo's hull of it would cost much per compile."""
    if num_vertices <= HULL_CACHE_MIN_VERTICES:
        return path
    return cached_hull(path, options.max_hull_vertices)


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
    import trimesh  # deferred: only external sets need mesh processing at load time

    try:
        data = path.read_bytes()
    except OSError as exc:
        raise AssetFileError(f"cannot read mesh file {path}: {exc}") from None
    if b"\x00" in data:
        raise CorruptFileError(f"mesh file {path} holds binary data; expected OBJ text")
    # Decoding here (bad bytes replaced) spares trimesh its charset guessing,
    # which needs an optional package, for OBJ files with non-UTF-8 comments.
    text = data.decode("utf-8", errors="replace")
    _check_vertices(path, text)
    try:
        with np.errstate(all="ignore"):
            loaded = trimesh.load(io.BytesIO(text.encode("utf-8")), file_type="obj", force="mesh",
                                  skip_materials=True)
    except Exception as exc:  # trimesh raises many types (ValueError, IndexError, import errors) on bad input
        _check_vertices(path, text, always=True)  # names a bad vertex line when that is the cause
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise CorruptFileError(f"cannot parse mesh file {path}: {type(exc).__name__}: {reason}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise CorruptFileError(f"mesh file {path} has no faces; expected a triangle mesh")
    if not np.isfinite(loaded.vertices).all():
        raise CorruptFileError(f"mesh file {path} has non-finite vertex coordinates")
    return loaded


def _check_vertices(path: Path, text: str, *, always: bool = False) -> None:
    """Raise CorruptFileError naming the first vertex (and its line) whose coordinates are not three finite numbers.

    trimesh drops vertices with NaN or infinite coordinates without a word, and the faces then
    hit the wrong ones. The line-by-line scan runs only when a vertex line may hold such a value
    (or ``always``, after trimesh failed), so that a clean 16k-face scan costs one regex search.
    """
    if not always and _SUSPECT_VERTEX.search(text) is None:
        return
    number = 0
    for line_number, line in enumerate(text.splitlines(), start=1):
        if not line.startswith(("v ", "v\t")):
            continue
        number += 1
        try:
            xyz = [float(v) for v in line.split()[1:4]]
        except ValueError:
            xyz = []
        if len(xyz) != 3 or not all(math.isfinite(v) for v in xyz):
            raise CorruptFileError(f"mesh file {path}: vertex {number} (line {line_number}: {line.strip()[:60]!r}) "
                                   "does not have three finite coordinates")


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
