"""Writing the generated ARC2017 catalog to disk.

Layout under the output folder (default ``<repo>/assets/objects``)::

    catalog.json                 list of per-object metadata, class-id order
    <name>/visual.obj            union of the parts with UVs (v, vt, f v/vt)
    <name>/texture.png           128x128 RGB texture
    <name>/collision_00.obj ...  one convex part per file (v, f)

All meshes are in metres in the object frame, whose origin is the centre of
mass. Output is deterministic: floats are written with fixed formatting, so
two runs give byte-identical files. Each file is written to a temporary name
in its folder and moved into place atomically.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import trimesh

from pilepick.assets.catalog import CATALOG_FILE, Catalog, load_catalog
from pilepick.assets.shapes import ObjectSpec, spec_by_name
from pilepick.assets.textures import dominant_rgba, make_texture

DECIMALS = 6  # metres -> micrometre resolution in the OBJ files


def default_output_dir() -> Path:
    """The repository's ``assets/objects`` folder."""
    return Path(__file__).resolve().parents[2] / "assets" / "objects"


@dataclass(frozen=True)
class BuiltObject:
    """One object after centring: parts in metres, COM at the origin."""

    name: str
    class_id: int
    mass: float  # kg
    kind: str
    parts: tuple[trimesh.Trimesh, ...]
    inertia: tuple[float, float, float]  # kg m^2, diagonal about the COM, object axes

    @property
    def size(self) -> tuple[float, float, float]:
        """Extents of the union of the parts, metres."""
        verts = np.concatenate([p.vertices for p in self.parts])
        ext = verts.max(axis=0) - verts.min(axis=0)
        return (float(ext[0]), float(ext[1]), float(ext[2]))


def _round(values: np.ndarray) -> np.ndarray:
    # Adding 0.0 turns -0.0 into 0.0 so that the written text is stable.
    return np.round(values, DECIMALS) + 0.0


def build_object(class_id: int, spec: ObjectSpec) -> BuiltObject:
    """Build ``spec``, move its centre of mass to the origin and compute inertia.

    Parts are assumed to share one uniform density; their small overlaps are
    counted twice, which shifts the inertia by well under a percent.
    """
    raw = spec.build()
    volumes = np.array([p.volume for p in raw])
    centroids = np.array([p.center_mass for p in raw])
    com = (volumes[:, None] * centroids).sum(axis=0) / volumes.sum()
    parts = tuple(trimesh.convex.convex_hull(_round(p.vertices - com)) for p in raw)
    return BuiltObject(spec.name, class_id, spec.mass, spec.kind, parts, _inertia_diagonal(parts, spec.mass))


def _inertia_diagonal(parts: Sequence[trimesh.Trimesh], mass: float) -> tuple[float, float, float]:
    """Diagonal of the inertia tensor about the origin, parts of uniform density scaled to ``mass``."""
    total = np.zeros((3, 3))
    volume = 0.0
    for part in parts:
        d = part.center_mass
        # moment_inertia is about the part's own COM at unit density; shift it to the origin.
        total += part.moment_inertia + part.volume * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
        volume += part.volume
    diag = np.diag(total) * (mass / volume)
    return (float(diag[0]), float(diag[1]), float(diag[2]))


def box_uv(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Box-projection UVs: unique ``uv`` pairs and a per-corner index array.

    Each triangle is projected along the axis its normal points most along;
    faces pointing along z map (x, y) onto the whole texture, so the top face
    shows the full pattern with +y at the image's top. Side faces map their
    horizontal coordinate to u and z to v.
    """
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    unit = (vertices - lo) / np.maximum(hi - lo, 1e-9)
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    dominant = np.argmax(np.abs(normals), axis=1)
    projections = {0: (1, 2), 1: (0, 2), 2: (0, 1)}
    corner_uv = np.empty((len(faces), 3, 2))
    for axis, (a, b) in projections.items():
        sel = dominant == axis
        corner_uv[sel] = unit[faces[sel]][:, :, [a, b]]
    flat = _round(corner_uv.reshape(-1, 2))
    uv, inverse = np.unique(flat, axis=0, return_inverse=True)
    return uv, inverse.reshape(-1, 3)


def _fmt_rows(prefix: str, rows: np.ndarray) -> list[str]:
    return [prefix + " " + " ".join(f"{v:.{DECIMALS}f}" for v in row) for row in rows]


def visual_obj_text(obj: BuiltObject) -> str:
    """OBJ text of the union of the parts with box-projected UVs."""
    vertices = np.concatenate([p.vertices for p in obj.parts])
    offsets = np.cumsum([0] + [len(p.vertices) for p in obj.parts[:-1]])
    faces = np.concatenate([p.faces + off for p, off in zip(obj.parts, offsets, strict=True)])
    uv, uv_index = box_uv(vertices, faces)
    lines = [f"# pilepick visual mesh of {obj.name} (class {obj.class_id}); metres, origin at the centre of mass"]
    lines += _fmt_rows("v", _round(vertices))
    lines += _fmt_rows("vt", uv)
    lines += [
        "f " + " ".join(f"{v + 1}/{t + 1}" for v, t in zip(face, tex, strict=True))
        for face, tex in zip(faces, uv_index, strict=True)
    ]
    return "\n".join(lines) + "\n"


def collision_obj_text(obj: BuiltObject, index: int) -> str:
    """OBJ text of convex part ``index``."""
    part = obj.parts[index]
    lines = [f"# pilepick convex collision part {index} of {obj.name}; metres, object frame"]
    lines += _fmt_rows("v", _round(part.vertices))
    lines += ["f " + " ".join(str(v + 1) for v in face) for face in part.faces]
    return "\n".join(lines) + "\n"


def catalog_entry(obj: BuiltObject) -> dict[str, object]:
    """The catalog.json record of ``obj`` with rounded, stable numbers."""
    return {
        "name": obj.name,
        "class_id": obj.class_id,
        "mass": round(obj.mass, 6),
        "size": [round(v, DECIMALS) for v in obj.size],
        "inertia": [float(f"{v:.6e}") for v in obj.inertia],
        "com": [0.0, 0.0, 0.0],
        "num_parts": len(obj.parts),
        "kind": obj.kind,
        "rgba": list(dominant_rgba(obj.name)),
        "visual": "visual.obj",
        "texture": "texture.png",
        "collision": [f"collision_{k:02d}.obj" for k in range(len(obj.parts))],
    }


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _png_bytes(image: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:
        raise RuntimeError("OpenCV failed to encode a PNG")
    return buf.tobytes()


def write_object(obj: BuiltObject, out_dir: Path) -> dict[str, object]:
    """Write the files of ``obj`` under ``out_dir/<name>``; returns its catalog entry."""
    folder = out_dir / obj.name
    folder.mkdir(parents=True, exist_ok=True)
    _write_atomic(folder / "visual.obj", visual_obj_text(obj).encode("ascii"))
    _write_atomic(folder / "texture.png", _png_bytes(make_texture(obj.name, obj.class_id)))
    keep = set()
    for k in range(len(obj.parts)):
        name = f"collision_{k:02d}.obj"
        keep.add(name)
        _write_atomic(folder / name, collision_obj_text(obj, k).encode("ascii"))
    for stale in folder.glob("collision_*.obj"):  # left over from a version with more parts
        if stale.name not in keep:
            stale.unlink()
    return catalog_entry(obj)


def generate_catalog(out_dir: Path | str | None = None, names: Sequence[str] | None = None) -> Catalog:
    """Generate the catalog (all 40 classes, or ``names``) into ``out_dir`` and load it.

    ``out_dir`` defaults to :func:`default_output_dir`. The catalog.json
    written lists only the generated classes, with their ARC2017 class ids.
    Unknown names raise UnknownNameError before anything is written.
    """
    out = Path(out_dir) if out_dir is not None else default_output_dir()
    specs = spec_by_name(names)
    out.mkdir(parents=True, exist_ok=True)
    entries = [write_object(build_object(cid, spec), out) for cid, spec in specs]
    text = json.dumps(entries, indent=2) + "\n"
    _write_atomic(out / CATALOG_FILE, text.encode("ascii"))
    return load_catalog(out)
