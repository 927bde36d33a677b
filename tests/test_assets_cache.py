"""The cache of derived files: its location, capped textures keyed by content, cached hulls, races,
simplified visual meshes (faithful silhouettes, texture coordinates and seams)."""

from __future__ import annotations

import multiprocessing
import os
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest
import trimesh

from pilepick.assets import load_external
from pilepick.assets.cache import CACHE_ENV_VAR, cache_dir, cached_file
from pilepick.assets.derived import (DEFAULT_MAX_TEXTURE_SIZE, DEFAULT_MAX_VISUAL_FACES, HULL_CACHE_MIN_VERTICES,
                                     cached_hull, capped_texture, read_obj, simplified_mesh, triangle_count)
from pilepick.core.errors import CorruptFileError, InvalidArgumentError


@pytest.fixture()
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    folder = tmp_path / "cache"
    monkeypatch.setenv(CACHE_ENV_VAR, str(folder))
    return folder


def _noise_png(path: Path, width: int, height: int, seed: int = 0) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    cv2.imwrite(str(path), rng.integers(0, 256, (height, width, 3), dtype=np.uint8))
    return path


def _scan_folder(root: Path, name: str, texture_size: int, subdivisions: int = 4) -> Path:
    """One object without collision parts: a dense textured sphere (2562 vertices at 4 subdivisions)."""
    folder = root / name
    folder.mkdir(parents=True)
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.04)
    v = mesh.vertices
    lines = ["mtllib material.mtl", "usemtl skin"] + [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v]
    lines += [f"vt {0.5 + x * 10:.4f} {0.5 + y * 10:.4f}" for x, y, _ in v]
    lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in mesh.faces + 1]
    (folder / f"{name}.obj").write_text("\n".join(lines) + "\n")
    (folder / "material.mtl").write_text("newmtl skin\nmap_Kd texture.png\n")
    _noise_png(folder / "texture.png", texture_size, texture_size)
    (folder / "metadata.json").write_text('{"mass": 0.2}')
    return folder


def _load(root: Path, **kw: object):  # noqa: ANN202
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return load_external(root, **kw)


def test_cache_dir_follows_the_variable_then_xdg_then_home(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv(CACHE_ENV_VAR, str(tmp_path / "mine"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "mine"
    monkeypatch.delenv(CACHE_ENV_VAR)
    assert cache_dir() == tmp_path / "xdg" / "pilepick"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/path")  # the XDG spec: ignore relative paths
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == tmp_path / "home" / ".cache" / "pilepick"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache_dir() == tmp_path / "home" / ".cache" / "pilepick"


def test_a_large_texture_is_resampled_once_into_the_cache_keyed_by_content(cache: Path, tmp_path: Path) -> None:
    src = _noise_png(tmp_path / "set" / "big.png", 400, 200)
    before = src.read_bytes()
    capped = capped_texture(src, 100)
    assert capped.parent == cache / "textures"
    assert cv2.imread(str(capped)).shape == (50, 100, 3)  # longer side 100, aspect ratio kept
    assert src.read_bytes() == before and sorted(p.name for p in src.parent.iterdir()) == ["big.png"]
    stamp = capped.stat().st_mtime_ns
    copy = tmp_path / "elsewhere" / "same.png"
    copy.parent.mkdir()
    copy.write_bytes(before)
    assert capped_texture(copy, 100) == capped  # same bytes, same entry, not made again
    assert capped.stat().st_mtime_ns == stamp
    assert capped_texture(src, 200) != capped  # the cap is in the key
    _noise_png(src, 400, 200, seed=1)  # edited: a new entry
    assert capped_texture(src, 100) != capped
    assert not list((cache / "textures").glob(".*"))  # no temporary files left


def test_small_png_is_used_as_is_and_jpeg_becomes_png(cache: Path, tmp_path: Path) -> None:
    small = _noise_png(tmp_path / "small.png", 64, 64)
    assert capped_texture(small, DEFAULT_MAX_TEXTURE_SIZE) == small
    assert capped_texture(small, None) == small
    jpeg = tmp_path / "photo.jpg"
    cv2.imwrite(str(jpeg), cv2.imread(str(small)))
    converted = capped_texture(jpeg, None)  # MuJoCo reads PNG only
    assert converted.suffix == ".png" and cv2.imread(str(converted)).shape == (64, 64, 3)


def test_unreadable_texture_is_named(cache: Path, tmp_path: Path) -> None:
    bad = tmp_path / "broken.png"
    bad.write_bytes(b"not a png at all")
    with pytest.raises(CorruptFileError, match=r"texture .*broken\.png is not a readable image"):
        capped_texture(bad, 16)


def test_unwritable_cache_is_one_clear_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    monkeypatch.setenv(CACHE_ENV_VAR, str(blocker / "cache"))  # a folder below a file cannot be made
    with pytest.raises(InvalidArgumentError, match=f"cannot write the pilepick cache folder.*{CACHE_ENV_VAR}"):
        cached_file("textures", "x.png", lambda: b"data")


def test_load_external_caps_textures_and_caches_the_hull(cache: Path, tmp_path: Path) -> None:
    from pilepick.sim.scene import build_scene

    root = tmp_path / "scans"
    folder = _scan_folder(root, "ball", 256)
    full = _load(root, max_texture_size=None).get("ball")
    assert full.texture == folder / "texture.png"
    capped = _load(root, max_texture_size=64).get("ball")
    assert capped.texture.parent == cache / "textures"
    assert cv2.imread(str(capped.texture)).shape == (64, 64, 3)
    assert capped.rgba == pytest.approx(full.rgba, abs=0.01)  # the mean colour survives area averaging
    # 2562 vertices: the collision mesh is MuJoCo's 48-vertex hull, made once and cached.
    assert len(trimesh.load(folder / "ball.obj", force="mesh").vertices) > HULL_CACHE_MIN_VERTICES
    (hull,) = capped.collision_meshes
    assert hull.parent == cache / "hulls" and capped.collision_is_hull
    scene = build_scene([capped])
    mesh_id = scene.model.mesh("ball_1/col0").id
    assert int(scene.model.mesh_graph[scene.model.mesh_graphadr[mesh_id]]) == 48
    assert scene.model.tex_height[0] == 64
    assert sorted(p.name for p in folder.iterdir()) == ["ball.obj", "material.mtl", "metadata.json", "texture.png"]


def test_cached_hull_is_the_hull_mujoco_computes(cache: Path, tmp_path: Path) -> None:
    """The collision shape is unchanged: same support points (to float precision) in every direction."""
    import mujoco

    root = tmp_path / "scans"
    folder = _scan_folder(root, "ball", 16)
    path = folder / "ball.obj"

    def world_hull(mesh_file: Path, cap: int | None) -> np.ndarray:
        spec = mujoco.MjSpec()
        mesh = spec.add_mesh(name="m", file=str(mesh_file))
        if cap is not None:
            mesh.maxhullvert = cap
        body = spec.worldbody.add_body(pos=(0.1, -0.2, 0.3))
        body.add_freejoint()
        body.explicitinertial, body.mass, body.inertia = True, 1.0, (1e-3, 1e-3, 1e-3)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="m", density=0.0)
        model = spec.compile()
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        graph = model.mesh_graph[model.mesh_graphadr[0]:]
        ids = graph[2 + int(graph[0]):2 + 2 * int(graph[0])]
        local = model.mesh_vert[ids].astype(np.float64)
        return local @ data.geom_xmat[0].reshape(3, 3).T + data.geom_xpos[0]

    directions = np.random.default_rng(0).normal(size=(200, 3))
    for cap in (48, None):
        original, cached = world_hull(path, cap), world_hull(cached_hull(path, cap), cap)
        assert len(original) == len(cached)
        np.testing.assert_allclose((directions @ cached.T).max(axis=1), (directions @ original.T).max(axis=1),
                                   atol=1e-6)


def _write_entry(args: tuple[str, int]) -> str:
    folder, seed = args
    os.environ[CACHE_ENV_VAR] = folder
    payload = bytes([seed % 7]) * 200_000  # every racer makes the same bytes for one key
    return str(cached_file("race", "entry.bin", lambda: payload))


def test_racing_processes_leave_one_complete_entry(tmp_path: Path) -> None:
    folder = str(tmp_path / "cache")
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        paths = pool.map(_write_entry, [(folder, 0)] * 8)
    assert len(set(paths)) == 1
    entry = Path(paths[0])
    assert entry.read_bytes() == bytes([0]) * 200_000
    assert [p.name for p in entry.parent.iterdir()] == ["entry.bin"]  # no temporary file left behind


def test_a_scans_geometry_is_cached_and_a_warm_load_needs_no_trimesh(cache: Path, tmp_path: Path) -> None:
    import subprocess
    import sys

    root = tmp_path / "scans"
    _scan_folder(root, "ball", 32, subdivisions=5)  # 10k vertices: a 1 MB OBJ
    cold = _load(root)
    assert len(list((cache / "geometry").glob("*.json"))) == 1
    assert list(_load(root)) == list(cold)  # the very same values from the cache
    script = ("import sys, warnings; warnings.simplefilter('ignore'); from pilepick.assets import load_external; "
              f"m = load_external({str(root)!r}).get('ball'); print(m.mass, 'trimesh' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True,
                         env={**os.environ, CACHE_ENV_VAR: str(cache)})
    assert out.stdout.split() == [repr(cold.get("ball").mass), "False"]


# ----------------------------------------------------------------------------- simplified visual meshes
def _write_obj(path: Path, positions: np.ndarray, uvs: np.ndarray, faces: np.ndarray, face_uvs: np.ndarray) -> Path:
    """An OBJ with positions and uvs indexed apart (``f v/vt``), using ``material.mtl``."""
    lines = ["mtllib material.mtl", "usemtl skin"] + [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in positions]
    lines += [f"vt {u:.6f} {v:.6f}" for u, v in uvs]
    lines += [f"f {a}/{ta} {b}/{tb} {c}/{tc}" for (a, b, c), (ta, tb, tc) in zip(faces + 1, face_uvs + 1)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _torus_folder(root: Path, name: str = "ring") -> Path:
    """A non-convex textured object (a torus 14 cm across, 16384 faces, planar uvs) without collision parts."""
    folder = root / name
    folder.mkdir(parents=True)
    mesh = trimesh.creation.torus(0.05, 0.02, major_sections=128, minor_sections=64)
    uvs = (mesh.vertices[:, :2] + 0.07) / 0.14
    _write_obj(folder / f"{name}.obj", mesh.vertices, uvs, mesh.faces, mesh.faces)
    (folder / "material.mtl").write_text("newmtl skin\nmap_Kd texture.png\n")
    _noise_png(folder / "texture.png", 64, 64)
    (folder / "metadata.json").write_text('{"mass": 0.2}')
    return folder


def _charted_box(path: Path, subdivisions: int = 5) -> Path:
    """A box whose 6 sides are 6 texture charts: the vertices of its edges have one position and
    2-3 uvs (a seam, as in scans' texture atlases)."""
    mesh = trimesh.creation.box((0.1, 0.06, 0.04))
    for _ in range(subdivisions):
        mesh = mesh.subdivide()
    normals = mesh.face_normals
    side = np.argmax(np.abs(normals), axis=1) * 2 + (normals[np.arange(len(normals)), np.argmax(np.abs(normals),
                                                                                               axis=1)] > 0)
    uvs, face_uvs, index = [], np.zeros_like(mesh.faces), {}
    for f, (corners, chart) in enumerate(zip(mesh.faces, side)):
        axes = [a for a in range(3) if a != chart // 2]
        for k, vertex in enumerate(corners):
            key = (int(vertex), int(chart))
            if key not in index:
                index[key] = len(uvs)
                x, y = mesh.vertices[vertex, axes] + 0.05
                uvs.append((chart / 6 + x / 0.6, y / 0.1))  # chart c in the strip [c/6, (c+1)/6)
            face_uvs[f, k] = index[key]
    return _write_obj(path, mesh.vertices, np.array(uvs), mesh.faces, face_uvs)


def test_a_dense_visual_mesh_is_simplified_once_into_the_cache(cache: Path, tmp_path: Path) -> None:
    root = tmp_path / "scans"
    folder = _torus_folder(root)
    before = sorted(p.name for p in folder.iterdir())
    full = _load(root, max_visual_faces=None).get("ring")
    light = _load(root, max_visual_faces=2000).get("ring")
    assert full.visual_mesh == folder / "ring.obj"
    assert light.visual_mesh.parent == cache / "meshes"
    assert 1900 <= len(read_obj(light.visual_mesh).faces) <= 2000
    # Collision, mass, inertia and size come from the file: unchanged.
    assert light.collision_meshes == full.collision_meshes
    assert (light.mass, light.inertia, light.com, light.size) == (full.mass, full.inertia, full.com, full.size)
    stamp = light.visual_mesh.stat().st_mtime_ns
    assert _load(root, max_visual_faces=2000).get("ring").visual_mesh == light.visual_mesh  # made once
    assert light.visual_mesh.stat().st_mtime_ns == stamp
    assert _load(root, max_visual_faces=20000).get("ring").visual_mesh == folder / "ring.obj"  # within the cap
    assert sorted(p.name for p in folder.iterdir()) == before  # nothing written into the set


def test_a_simplified_mesh_keeps_the_files_vertices_and_uvs(cache: Path, tmp_path: Path) -> None:
    source = _torus_folder(tmp_path) / "ring.obj"
    original, light = read_obj(source), read_obj(simplified_mesh(source, 1000))
    pairs = {(tuple(np.round(original.positions[v], 6)), tuple(np.round(original.uvs[t], 6)))
             for v, t in zip(original.faces.ravel(), original.face_uvs.ravel())}
    kept = {(tuple(np.round(light.positions[v], 6)), tuple(np.round(light.uvs[t], 6)))
            for v, t in zip(light.faces.ravel(), light.face_uvs.ravel())}
    assert kept <= pairs  # each vertex is one of the file's, with its own texture coordinates


def test_texture_seams_stay_closed_when_simplified(cache: Path, tmp_path: Path) -> None:
    source = _charted_box(tmp_path / "box.obj")
    original = read_obj(source)
    light = read_obj(simplified_mesh(source, 1000))
    assert len(light.faces) <= 1000 < len(original.faces)
    assert len(light.uvs) > len(light.positions)  # a seam is one position with a uv per chart, as in the file
    edges = np.isclose(np.abs(original.positions), [0.05, 0.03, 0.02]).sum(axis=1) >= 2  # on the box's edges
    kept = {tuple(p) for p in np.round(light.positions, 6)}
    assert {tuple(p) for p in np.round(original.positions[edges], 6)} <= kept  # every seam vertex stays
    welded = trimesh.Trimesh(light.positions, light.faces, process=True)
    assert welded.is_watertight  # no crack along a seam
    assert welded.volume == pytest.approx(0.1 * 0.06 * 0.04, rel=1e-6)


def test_a_simplified_mesh_renders_the_same_silhouette(cache: Path, tmp_path: Path) -> None:
    """Visible and amodal masks are rendered from the visual meshes: IoU >= 0.98 of the full mesh's."""
    from dataclasses import replace

    from pilepick.sim.render import SceneRenderer
    from pilepick.sim.scene import build_scene

    root = tmp_path / "scans"
    _torus_folder(root)
    full = _load(root, max_visual_faces=None).get("ring")
    light = replace(_load(root).get("ring"), class_id=2)  # simplified at the default; its own mesh asset
    assert len(read_obj(light.visual_mesh).faces) <= DEFAULT_MAX_VISUAL_FACES
    scene = build_scene([full, light])
    cx, cy = scene.layout.source_bin.center
    rng = np.random.default_rng(0)
    with SceneRenderer(scene, 320, 240) as renderer:
        for _ in range(4):
            quat = rng.normal(size=4)
            masks = []
            for k in (0, 1):
                scene.park_object(1 - k)
                scene.set_object_pose(k, np.array([cx, cy, 0.1, *quat / np.linalg.norm(quat)]))
                scene.wake()
                masks.append(renderer.amodal_mask(k))
            assert masks[0].sum() > 500
            iou = (masks[0] & masks[1]).sum() / (masks[0] | masks[1]).sum()
            assert iou >= 0.98


def test_read_obj_fans_polygons_and_resolves_negative_indices(tmp_path: Path) -> None:
    path = tmp_path / "quad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                    "f -4/-4 -3/-3 -2/-2 -1/-1\n")
    mesh = read_obj(path)
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3]])
    np.testing.assert_array_equal(mesh.face_uvs, mesh.faces)
    assert triangle_count(path.read_bytes()) == 2
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 7\n")
    with pytest.raises(CorruptFileError, match=r"quad\.obj: triangle 1 refers to vertex 7, out of range"):
        read_obj(path)


@pytest.mark.parametrize("value", [0, 3, -1, 2.5, True, "5000"])
def test_bad_max_visual_faces(tmp_path: Path, value: object) -> None:
    _scan_folder(tmp_path / "set", "ball", 16, subdivisions=1)
    with pytest.raises(InvalidArgumentError, match="max_visual_faces must be None or an int >= 4"):
        load_external(tmp_path / "set", max_visual_faces=value)
