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
  units. MuJoCo's hull of that hull is the same polytope, so collisions are unchanged.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from pilepick.assets.cache import cached_file, content_hash
from pilepick.core.errors import CorruptFileError

__all__ = ["DEFAULT_MAX_TEXTURE_SIZE", "HULL_CACHE_MIN_VERTICES", "cached_hull", "capped_texture", "texture_size"]

#: Longest texture side, pixels, of the loader's default: the largest cap that keeps piles of
#: scans within 2x of a catalog pile's build time (the goal set for scans). Measured with
#: ``benchmarks/objects.py`` (10 scans of 16k faces with 4096 x 4096 textures, 8-object piles,
#: AMD EPYC, 2 shared cores): pile build 10.8x the catalog's uncapped, 2.22x at 2048, 1.63x at
#: 1024, 1.17x at 512; env reset 6.8x, 2.85x, 1.47x, 1.22x. 1024 keeps 4x the texels of 512
#: for the 640 x 480 oblique camera and videos; at the default 320 x 240 an object spans at most
#: ~100 pixels, so ``max_texture_size=512`` loses nothing there and saves ~0.1 s a pile.
DEFAULT_MAX_TEXTURE_SIZE = 1024
#: Collision meshes with more vertices than this get a cached hull (smaller ones cost MuJoCo
#: well under a millisecond per compile, and are used as they are).
HULL_CACHE_MIN_VERTICES = 500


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
