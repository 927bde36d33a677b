"""Lighter stand-ins for a scanned object's heavy files, made once and kept in the cache.

MuJoCo decodes every texture and computes every collision hull again at each scene compile,
and a pile compiles a scene. A scan's 4096 x 4096 texture (48 MB decoded) and the convex hull
of its 16k-face mesh cost about 0.15 s and 0.05 s per object per compile, and the textures
crowd MuJoCo's 512 MB asset cache. So the loader of external sets swaps in, from
:mod:`pilepick.assets.cache` (nothing is written to the set's folder):

* :func:`capped_texture`: the texture resampled so that its longer side is at most
  ``max_size`` pixels (area averaging, aspect ratio kept), as PNG (MuJoCo reads PNG only, so a
  JPEG texture of any size is converted too);
* :func:`cached_hull`: the collision hull MuJoCo itself computes for the mesh (capped at
  ``max_vertices`` through ``maxhullvert``), written as a small OBJ in the mesh file's frame and
  units. MuJoCo's hull of that hull is the same polytope, so collisions are unchanged;
* :func:`simplified_mesh`: a visual mesh of more than ``max_faces`` triangles simplified to about
  ``max_faces`` (quadric edge collapses, ``fast-simplification``): a subset of the file's
  vertices, each with its position and texture coordinates, so in the file's frame and units.
  MuJoCo keeps each visual mesh's faces, normals and ray-casting tree in the model and again in
  its asset cache, and OpenGL one more copy: compiling 8 scans of 16k faces (textures left out)
  took 142 MB more than 8 catalog objects, 43 MB at 4k faces.
"""

from __future__ import annotations

import io
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pilepick.assets.cache import cache_dir, cached_file, content_hash
from pilepick.core.errors import CorruptFileError, InvalidArgumentError

__all__ = ["DEFAULT_MAX_TEXTURE_SIZE", "DEFAULT_MAX_VISUAL_FACES", "HULL_CACHE_MIN_VERTICES", "ObjMesh", "cached_hull",
           "capped_texture", "check_caps", "read_obj", "simplified_mesh", "texture_size", "triangle_count"]

#: Longest texture side, pixels, of the loader's default: the largest cap that keeps piles of
#: scans within 2x of a catalog pile's build time (the goal set for scans). Measured with
#: ``benchmarks/objects.py`` (10 scans of 16k faces with 4096 x 4096 textures, 8-object piles,
#: AMD EPYC, 2 shared cores): pile build 10.8x the catalog's uncapped, 2.22x at 2048, 1.63x at
#: 1024, 1.17x at 512; env reset 6.8x, 2.85x, 1.47x, 1.22x. 1024 keeps 4x the texels of 512
#: for the 640 x 480 oblique camera and videos; at the default 320 x 240 an object spans at most
#: ~100 pixels, so ``max_texture_size=512`` loses nothing there and saves ~0.1 s a pile.
DEFAULT_MAX_TEXTURE_SIZE = 1024
#: Triangles of each visual mesh at most, of the loader's default (see :func:`simplified_mesh`):
#: a cap that keeps the peak memory of a process piling scans within 1.5x of a catalog's (the
#: goal set for scans) with room for meshes whose seams keep more faces. Measured with
#: ``benchmarks/objects.py`` (the scans above at the 1024 texture cap, same machine): peak RSS
#: 1.56x the catalog's uncapped, 1.37x at 8000, 1.31x at 5000, 1.28x at 2500; the amodal masks'
#: IoU with the full meshes' (640 x 480, 40 random poses) at worst 0.991, 0.982, 0.965 (median
#: 0.998, 0.996, 0.996). The demo set's meshes (512-4608 faces) stay as they are.
DEFAULT_MAX_VISUAL_FACES = 5000
#: Collision meshes with more vertices than this get a cached hull (smaller ones cost MuJoCo
#: well under a millisecond per compile, and are used as they are).
HULL_CACHE_MIN_VERTICES = 500


def check_caps(max_texture_size: object, max_visual_faces: object) -> None:
    """InvalidArgumentError unless ``max_texture_size`` is None or an int >= 1 (pixels) and
    ``max_visual_faces`` None or an int >= 4 (triangles)."""
    for name, value, low, unit in (("max_texture_size", max_texture_size, 1, "pixels"),
                                   ("max_visual_faces", max_visual_faces, 4, "triangles")):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < low):
            raise InvalidArgumentError(f"{name} must be None or an int >= {low} ({unit}), got {value!r}")


def texture_size(path: Path) -> tuple[int, int]:
    """(width, height) of an image file in pixels, read from its header.

    Raises CorruptFileError naming the file when it is not a readable image.
    """
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            return image.size
    except (UnidentifiedImageError, OSError, ValueError) as exc:
        raise CorruptFileError(f"texture {path} is not a readable image ({type(exc).__name__})") from None


def capped_texture(path: Path, max_size: int | None) -> Path:
    """``path`` itself when it is a PNG no larger than ``max_size`` (or ``max_size`` is None and it
    is a PNG), else the cached PNG of it resampled to at most ``max_size`` pixels a side.

    Raises CorruptFileError naming the file when it cannot be decoded.
    """
    width, height = texture_size(path)
    is_png = path.suffix.lower() == ".png"
    if is_png and (max_size is None or max(width, height) <= max_size):
        return path
    cap = max(width, height) if max_size is None else min(max_size, max(width, height))
    name = f"{content_hash(path)}-{cap}.png"
    return cached_file("textures", name, lambda: _resampled_png(path, cap))


def _resampled_png(path: Path, cap: int) -> bytes:
    import cv2

    data = np.frombuffer(path.read_bytes(), np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise CorruptFileError(f"texture {path} cannot be decoded")
    if image.dtype == np.uint16:
        image = (image // 257).astype(np.uint8)
    elif image.dtype != np.uint8:
        raise CorruptFileError(f"texture {path} is {image.dtype}; expected an 8- or 16-bit image")
    height, width = image.shape[:2]
    scale = cap / max(height, width)
    if scale < 1.0:
        size = (max(1, round(width * scale)), max(1, round(height * scale)))
        image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    ok, buffer = cv2.imencode(".png", image)
    if not ok:
        raise CorruptFileError(f"texture {path} cannot be written as PNG")
    return buffer.tobytes()


def cached_hull(path: Path, max_vertices: int | None) -> Path:
    """A cached OBJ of the convex hull MuJoCo computes for the mesh in ``path`` (at most
    ``max_vertices`` vertices; None: the full hull), in the file's own frame and units.

    Raises CorruptFileError in one line naming the file when MuJoCo cannot make the hull (a
    flat or degenerate mesh).
    """
    cap = "full" if max_vertices is None else str(max_vertices)
    return cached_file("hulls", f"{content_hash(path)}-{cap}.obj", lambda: _hull_obj(path, max_vertices))


def _hull_obj(path: Path, max_vertices: int | None) -> bytes:
    import mujoco

    spec = mujoco.MjSpec()
    mesh = spec.add_mesh(name="part", file=str(path))
    if max_vertices is not None:
        mesh.maxhullvert = max_vertices
    body = spec.worldbody.add_body()
    body.add_freejoint()
    body.explicitinertial, body.mass, body.inertia = True, 1.0, (1e-3, 1e-3, 1e-3)
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="part", density=0.0)
    try:
        model = spec.compile()
    except ValueError as exc:
        reason = str(exc).splitlines()[0].removeprefix("Error: ").replace("mesh 'part' ", "it ")
        raise CorruptFileError(f"mesh file {path}: MuJoCo cannot make its convex hull: {reason}") from None
    vertices, faces = _hull_of(model)
    out = io.StringIO()
    out.write(f"# convex hull of {path.name} ({len(vertices)} vertices), made by pilepick\n")
    for x, y, z in vertices:
        out.write(f"v {x:.9g} {y:.9g} {z:.9g}\n")
    for a, b, c in faces:
        out.write(f"f {a + 1} {b + 1} {c + 1}\n")
    return out.getvalue().encode()


def _hull_of(model) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001 - mujoco.MjModel
    """(V, 3) vertices in the mesh file's frame and (F, 3) outward faces of mesh 0's hull graph.

    The graph is ``[nvert, nface, vert_edgeadr(nvert), vert_globalid(nvert),
    edge_localid(nvert + 3 nface), face_globalid(3 nface)]``; MuJoCo stores the mesh's vertices
    moved to its centre of mass and principal axes (``mesh_pos``, ``mesh_quat``), undone here.
    """
    import mujoco

    graph = model.mesh_graph[model.mesh_graphadr[0]:]
    nvert, nface = int(graph[0]), int(graph[1])
    global_ids = graph[2 + nvert:2 + 2 * nvert]
    start = 2 + 3 * nvert + 3 * nface
    face_ids = graph[start:start + 3 * nface].reshape(nface, 3)
    first = model.mesh_vertadr[0]
    local = model.mesh_vert[first:first + model.mesh_vertnum[0]].astype(np.float64)[global_ids]
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, model.mesh_quat[0])
    vertices = local @ rotation.reshape(3, 3).T + model.mesh_pos[0]
    position = {int(g): k for k, g in enumerate(global_ids)}
    faces = np.vectorize(position.__getitem__)(face_ids)
    tri = vertices[faces]
    if np.einsum("ij,ij->", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) < 0:
        faces = faces[:, ::-1]
    return vertices, faces


# ----------------------------------------------------------------------------- visual meshes
# A face line's vertex references ("f 1/2/3 4/5/6 7/8/9", "f 1 2 3", "f 1//3 ..."), one group per line.
_FACE_LINE = re.compile(rb"^f[ \t]+(.*?)\s*$", re.MULTILINE)


def triangle_count(data: bytes) -> int:
    """Triangles of the OBJ text ``data`` (a polygon of n corners counts n - 2), without parsing it."""
    return sum(max(len(refs.split()) - 2, 0) for refs in _FACE_LINE.findall(data))


def _more_triangles_than(data: bytes, limit: int) -> bool:
    """Whether the OBJ text ``data`` has more than ``limit`` triangles; counting its face lines is
    enough when they alone are more (each is one triangle at least)."""
    face_lines = data.count(b"\nf ") + data.count(b"\nf\t") + data.startswith((b"f ", b"f\t"))
    return face_lines > limit or triangle_count(data) > limit


@dataclass(frozen=True)
class ObjMesh:
    """The triangles of an OBJ file, as its own indices.

    Attributes:
        positions: (V, 3) float64, the file's ``v`` lines (file units and frame).
        uvs: (T, 2) float64, its ``vt`` lines; (0, 2) when it has none.
        faces: (F, 3) int64 0-based indices into ``positions``; polygons are fanned into triangles.
        face_uvs: (F, 3) int64 0-based indices into ``uvs``, or None when a corner has no ``vt``.
    """

    positions: np.ndarray
    uvs: np.ndarray
    faces: np.ndarray
    face_uvs: np.ndarray | None


def read_obj(path: Path) -> ObjMesh:
    """The triangles, positions and texture coordinates of the OBJ file ``path`` (normals, groups
    and materials are left out).

    Raises CorruptFileError naming the file for a line that cannot be read, an index out of range,
    or a file without faces.
    """
    positions: list[list[str]] = []
    uvs: list[list[str]] = []
    # Per face line: its corners' 1-based (or negative) position and uv references (0: no uv), and
    # how many positions and uvs came before it (what a negative reference counts back from).
    refs: list[tuple[list[int], list[int], int, int]] = []
    text = path.read_bytes().decode("utf-8", errors="replace")
    try:
        for line in text.splitlines():
            tokens = line.split()
            if not tokens:
                continue
            if tokens[0] == "v":
                positions.append(tokens[1:4])
            elif tokens[0] == "vt":
                uvs.append((tokens[1:3] + ["0"])[:2])  # "vt u" means v = 0
            elif tokens[0] == "f" and len(tokens) >= 4:
                corners = [t.split("/") for t in tokens[1:]]
                uv_refs = [int(c[1]) if len(c) > 1 and c[1] else 0 for c in corners]
                refs.append(([int(c[0]) for c in corners], uv_refs, len(positions), len(uvs)))
        position_array = np.array(positions, dtype=np.float64)
        uv_array = np.array(uvs, dtype=np.float64)
    except ValueError as exc:
        raise CorruptFileError(f"mesh file {path}: a 'v', 'vt' or 'f' line cannot be read ({exc})") from None
    if not refs:
        raise CorruptFileError(f"mesh file {path} has no faces; expected a triangle mesh")
    if position_array.ndim != 2 or position_array.shape[1] != 3 or (uvs and (uv_array.ndim != 2
                                                                            or uv_array.shape[1] != 2)):
        raise CorruptFileError(f"mesh file {path}: a 'v' line without 3 coordinates or a 'vt' line without 2")
    faces, face_uvs, before_v, before_vt = _fan(refs)
    faces = _resolve(path, faces, before_v, len(positions), "vertex")
    has_uvs = bool(uvs) and bool((face_uvs != 0).all())
    return ObjMesh(positions=position_array, uvs=uv_array.reshape(-1, 2), faces=faces,
                   face_uvs=_resolve(path, face_uvs, before_vt, len(uvs), "texture coordinate") if has_uvs else None)


def _fan(refs: list[tuple[list[int], list[int], int, int]]) -> tuple[np.ndarray, ...]:
    """(F, 3) position and uv references of the triangles fanned from each polygon (0, k, k + 1),
    and (F,) the counts of positions and uvs before each one's line."""
    faces, face_uvs, before_v, before_vt = [], [], [], []
    for pos, uv, nv, nt in refs:
        for k in range(1, len(pos) - 1):
            faces.append((pos[0], pos[k], pos[k + 1]))
            face_uvs.append((uv[0], uv[k], uv[k + 1]))
            before_v.append(nv)
            before_vt.append(nt)
    return (np.array(faces, dtype=np.int64), np.array(face_uvs, dtype=np.int64), np.array(before_v, dtype=np.int64),
            np.array(before_vt, dtype=np.int64))


def _resolve(path: Path, refs: np.ndarray, before: np.ndarray, total: int, what: str) -> np.ndarray:
    """0-based indices (F, 3) of OBJ references ``refs`` (F, 3): 1-based, or negative (counted back
    from the face's line, where ``before`` (F,) counts the items before each face's line); a
    CorruptFileError naming the first one out of range of the file's ``total`` items."""
    index = np.where(refs > 0, refs - 1, before[:, None] + refs)
    bad = (refs == 0) | (index < 0) | (index >= total)
    if bad.any():
        face, corner = (int(i) for i in np.argwhere(bad)[0])
        raise CorruptFileError(f"mesh file {path}: triangle {face + 1} refers to {what} {int(refs[face, corner])}, "
                               f"out of range (the file has {total})")
    return index


def simplified_mesh(path: Path, max_faces: int | None) -> Path:
    """``path`` itself when its OBJ has at most ``max_faces`` triangles (or ``max_faces`` is None),
    else the cached OBJ of it simplified to about ``max_faces`` triangles.

    The simplification collapses edges by quadric error and keeps every texture seam and open
    border as it is (their vertices stay, so the texture stays in place and no crack opens): a mesh
    whose seams hold many vertices keeps more than ``max_faces`` triangles. The vertices it keeps
    are the file's, with their positions and texture coordinates; normals are left to MuJoCo
    (smooth, from the faces).

    Raises CorruptFileError naming the file when it cannot be read or simplified.
    """
    if max_faces is None:
        return path
    name = f"{content_hash(path)}-{max_faces}.obj"
    if (cache_dir() / "meshes" / name).is_file():
        return cache_dir() / "meshes" / name
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise CorruptFileError(f"cannot read mesh file {path}: {exc.strerror or exc}") from None
    if not _more_triangles_than(data, max_faces):
        return path
    return cached_file("meshes", name, lambda: _simplified_obj(path, read_obj(path), max_faces))


def _simplified_obj(path: Path, mesh: ObjMesh, max_faces: int) -> bytes:
    """OBJ text of ``mesh`` simplified to about ``max_faces`` triangles (see :func:`simplified_mesh`)."""
    import fast_simplification

    # One vertex per (position, uv) pair: a texture seam is then an open border, which the
    # simplifier is told to keep.
    uv_index = mesh.face_uvs if mesh.face_uvs is not None else np.zeros_like(mesh.faces)
    stride = max(len(mesh.uvs), 1)
    keys, corners = np.unique(mesh.faces * stride + uv_index, return_inverse=True)
    sources = np.stack([keys // stride, keys % stride], axis=1)  # (file position, file uv) of each vertex
    faces = corners.reshape(-1, 3)
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    if len(faces) <= max_faces:
        return _obj_text(path, mesh, faces, sources)
    points = mesh.positions[sources[:, 0]]
    try:
        _, _, collapses = fast_simplification.simplify(points, faces, target_count=max_faces, return_collapses=True,
                                                       preserve_border=True)
        new_points, new_faces, mapping = fast_simplification.replay_simplification(points, faces, collapses)
    except (ValueError, RuntimeError) as exc:
        raise CorruptFileError(f"mesh file {path} cannot be simplified: {exc}") from None
    kept = _nearest_of_group(points, np.asarray(new_points, dtype=np.float64), np.asarray(mapping, dtype=np.int64))
    return _obj_text(path, mesh, np.asarray(new_faces, dtype=np.int64), sources[kept])


def _nearest_of_group(points: np.ndarray, new_points: np.ndarray, mapping: np.ndarray) -> np.ndarray:
    """(V',) for each new vertex, the old vertex nearest to it among those merged into it
    (``mapping``: (V,) old vertex -> new vertex).

    Nearly always the vertex the others were collapsed into. The simplified mesh keeps that
    vertex of the file, with its position and uv, rather than the simplifier's new position: the
    texture then stays where it was at every vertex (the colours of a scan's render change 2-3x
    less), and the silhouette follows the scan's own surface (IoU of the masks 0.982 at worst
    instead of 0.978 for the benchmark's set at 5000 faces).
    """
    distance = np.linalg.norm(new_points[mapping] - points, axis=1)
    order = np.lexsort((distance, mapping))  # by new vertex, nearest first
    groups, first = np.unique(mapping[order], return_index=True)
    nearest = np.full(len(new_points), -1, dtype=np.int64)
    nearest[groups] = order[first]
    if (nearest < 0).any():
        raise CorruptFileError("the simplified mesh has a vertex that no vertex of the file was merged into")
    return nearest


def _obj_text(path: Path, mesh: ObjMesh, faces: np.ndarray, sources: np.ndarray) -> bytes:
    """OBJ text of triangles ``faces`` (F, 3) over vertices that are the file's position
    ``sources[i, 0]`` with its uv ``sources[i, 1]``: positions and uvs indexed apart again, as in
    the file (the two sides of a texture seam share a position), so that MuJoCo's normals stay
    smooth across seams."""
    positions, position_of = np.unique(sources[:, 0], return_inverse=True)
    out = io.StringIO()
    out.write(f"# {path.name} simplified from {len(mesh.faces)} to {len(faces)} faces, made by pilepick\n")
    for x, y, z in mesh.positions[positions]:
        out.write(f"v {x:.9g} {y:.9g} {z:.9g}\n")
    if mesh.face_uvs is None:
        for a, b, c in position_of[faces] + 1:
            out.write(f"f {a} {b} {c}\n")
        return out.getvalue().encode()
    uvs, uv_of = np.unique(sources[:, 1], return_inverse=True)
    for u, v in mesh.uvs[uvs]:
        out.write(f"vt {u:.9g} {v:.9g}\n")
    for (a, b, c), (ta, tb, tc) in zip(position_of[faces] + 1, uv_of[faces] + 1):
        out.write(f"f {a}/{ta} {b}/{tb} {c}/{tc}\n")
    return out.getvalue().encode()
