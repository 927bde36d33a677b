"""Tests of the generated ARC2017 object catalog and its loader."""

from __future__ import annotations

import hashlib
import itertools
import json
import shutil
from pathlib import Path

import cv2
import mujoco
import numpy as np
import pytest
import trimesh

from pilepick.assets import ARC2017_NAMES, Catalog, default_assets_dir, generate_catalog, load_catalog
from pilepick.assets.__main__ import main as cli_main
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError, UnknownNameError

REPO = Path(__file__).resolve().parents[1]
ASSETS = REPO / "assets"
KINDS = {"flat", "elongated", "round", "boxy", "nonconvex"}


@pytest.fixture(scope="module")
def catalog() -> Catalog:
    return load_catalog(ASSETS)


@pytest.fixture(scope="module")
def entries() -> list[dict]:
    return json.loads((ASSETS / "objects" / "catalog.json").read_text())


def test_forty_classes_in_arc2017_order(catalog: Catalog) -> None:
    assert len(catalog) == 40
    assert catalog.names == ARC2017_NAMES
    assert [m.class_id for m in catalog] == list(range(1, 41))
    assert len(set(catalog.names)) == 40
    assert catalog[0].name == "avery_binder" and catalog[-1].name == "windex"
    assert catalog.by_class_id(16).name == "hand_weight"
    assert "windex" in catalog and "unicorn" not in catalog


def test_sizes_masses_and_inertia_are_physical(catalog: Catalog) -> None:
    for m in catalog:
        assert 0.03 <= max(m.size) <= 0.26, m.name
        assert min(m.size) >= 0.005, m.name
        assert 0.0 < m.mass < 2.0, m.name
        ixx, iyy, izz = m.inertia
        assert min(m.inertia) > 0.0, m.name
        # Diagonal elements of any inertia tensor satisfy the triangle inequality.
        assert ixx + iyy >= izz and iyy + izz >= ixx and izz + ixx >= iyy, m.name
        assert m.com == (0.0, 0.0, 0.0)
        assert all(0.0 <= c <= 1.0 for c in m.rgba) and m.rgba[3] == 1.0
        assert m.kind in KINDS


def test_all_kinds_present_and_enough_multipart_objects(catalog: Catalog, entries: list[dict]) -> None:
    assert {m.kind for m in catalog} == KINDS
    multipart = [m.name for m in catalog if m.num_parts >= 2]
    assert len(multipart) >= 8
    for name in ("hand_weight", "plastic_wine_glass", "toilet_brush", "duct_tape", "ice_cube_tray"):
        assert name in multipart
    assert [e["num_parts"] for e in entries] == [m.num_parts for m in catalog]


def test_files_exist_and_catalog_is_small(catalog: Catalog) -> None:
    total = 0
    for m in catalog:
        files = [m.visual_mesh, m.texture, *m.collision_meshes]
        assert all(f is not None and f.is_file() for f in files), m.name
        assert not m.collision_is_hull
        assert m.visual_mesh.parent == catalog.root / m.name
        total += sum(f.stat().st_size for f in files if f is not None)
    assert total < 5 * 1024 * 1024


def test_visual_mesh_has_uvs_and_com_at_origin(catalog: Catalog) -> None:
    for m in catalog:
        text = m.visual_mesh.read_text()
        assert "\nvt " in text and "/" in text.split("\nf ", 1)[1], m.name
        verts = np.array([line.split()[1:] for line in text.splitlines() if line.startswith("v ")], float)
        np.testing.assert_allclose(verts.max(0) - verts.min(0), m.size, atol=2e-6, err_msg=m.name)
        parts = [trimesh.load(p, force="mesh") for p in m.collision_meshes]
        vol = np.array([p.volume for p in parts])
        com = (vol[:, None] * np.array([p.center_mass for p in parts])).sum(0) / vol.sum()
        assert np.abs(com).max() < 1e-4, m.name


def test_collision_parts_are_convex_and_low_poly(catalog: Catalog) -> None:
    for m in catalog:
        for path in m.collision_meshes:
            part = trimesh.load(path, force="mesh")
            assert len(part.vertices) <= 200, path
            assert part.is_watertight and part.volume > 0, path
            assert part.convex_hull.volume == pytest.approx(part.volume, rel=1e-4), path


def test_textures_are_distinct_rgb_images(catalog: Catalog) -> None:
    hashes, means = set(), {}
    for m in catalog:
        assert m.texture is not None
        img = cv2.imread(str(m.texture), cv2.IMREAD_UNCHANGED)
        assert img.dtype == np.uint8 and img.shape in ((128, 128, 3), (256, 256, 3)), m.name
        hashes.add(hashlib.sha256(img.tobytes()).hexdigest())
        means[m.name] = img.reshape(-1, 3).mean(0)
    assert len(hashes) == 40
    closest = min(np.linalg.norm(means[a] - means[b]) for a, b in itertools.combinations(means, 2))
    assert closest > 8.0


def _add_object(spec: mujoco.MjSpec, m, pos: list[float]) -> None:  # noqa: ANN001
    spec.add_texture(name=f"{m.name}_tex", file=str(m.texture), type=mujoco.mjtTexture.mjTEXTURE_2D)
    mat = spec.add_material(name=f"{m.name}_mat")
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"{m.name}_tex"
    spec.add_mesh(name=f"{m.name}_visual", file=str(m.visual_mesh))
    body = spec.worldbody.add_body(name=m.name, pos=pos)
    body.add_freejoint()
    body.mass = m.mass
    body.inertia = list(m.inertia)
    body.explicitinertial = True
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname=f"{m.name}_visual",
        material=f"{m.name}_mat",
        contype=0,
        conaffinity=0,
        group=2,
    )
    for k, path in enumerate(m.collision_meshes):
        spec.add_mesh(name=f"{m.name}_col{k}", file=str(path))
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{m.name}_col{k}", group=3)


def test_mujoco_compiles_every_object(catalog: Catalog) -> None:
    spec = mujoco.MjSpec()
    for m in catalog:
        _add_object(spec, m, [0.0, 0.0, 0.4 * m.class_id])
    model = spec.compile()
    assert model.nbody == 41
    assert model.nmesh == 40 + sum(m.num_parts for m in catalog)
    assert model.ntex == 40 and model.nmeshtexcoord > 0
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data)
    assert np.isfinite(data.qpos).all()


def test_inertia_trace_matches_mujoco(catalog: Catalog) -> None:
    # The trace is invariant under rotation, so it can be checked against
    # MuJoCo's principal moments even for asymmetric objects.
    spec = mujoco.MjSpec()
    for m in catalog:
        body = spec.worldbody.add_body(name=m.name)
        for k, path in enumerate(m.collision_meshes):
            spec.add_mesh(name=f"{m.name}_col{k}", file=str(path))
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{m.name}_col{k}")
    model = spec.compile()
    for m in catalog:
        bid = model.body(m.name).id
        expected = model.body_inertia[bid].sum() * m.mass / model.body_mass[bid]
        assert sum(m.inertia) == pytest.approx(expected, rel=0.01), m.name


def test_get_unknown_name_raises_naming_it(catalog: Catalog) -> None:
    with pytest.raises(UnknownNameError, match="'wndex'.*'windex'"):
        catalog.get("wndex")
    with pytest.raises(KeyError, match="zzzz"):
        catalog.get("zzzz")
    with pytest.raises(UnknownNameError, match="41"):
        catalog.by_class_id(41)
    with pytest.raises(InvalidArgumentError):
        catalog.by_class_id("3")  # type: ignore[arg-type]


def test_subset_keeps_class_ids(catalog: Catalog) -> None:
    sub = catalog.subset(["windex", "balloons"])
    assert sub.names == ("balloons", "windex")
    assert [m.class_id for m in sub] == [2, 40]
    assert sub.root == catalog.root
    with pytest.raises(UnknownNameError):
        catalog.subset(["balloons", "nope"])
    with pytest.raises(InvalidArgumentError):
        catalog.subset(["balloons", "balloons"])


def test_load_catalog_accepts_objects_folder_and_env(monkeypatch: pytest.MonkeyPatch) -> None:
    assert load_catalog(ASSETS / "objects").names == ARC2017_NAMES
    monkeypatch.setenv("PILEPICK_ASSETS", str(ASSETS))
    assert default_assets_dir() == ASSETS
    assert len(load_catalog()) == 40


def test_load_catalog_missing_folder(tmp_path: Path) -> None:
    with pytest.raises(AssetFileError, match="nowhere"):
        load_catalog(tmp_path / "nowhere")
    with pytest.raises(AssetFileError, match="catalog.json"):
        load_catalog(tmp_path)


def _copy_objects(tmp_path: Path, names: list[str]) -> Path:
    root = tmp_path / "objects"
    root.mkdir()
    entries = [e for e in json.loads((ASSETS / "objects" / "catalog.json").read_text()) if e["name"] in names]
    for name in names:
        shutil.copytree(ASSETS / "objects" / name, root / name)
    (root / "catalog.json").write_text(json.dumps(entries))
    return root


def test_corrupt_catalog_json_names_the_file(tmp_path: Path) -> None:
    root = _copy_objects(tmp_path, ["balloons"])
    path = root / "catalog.json"
    path.write_text('[{"name": "balloons", ')
    with pytest.raises(CorruptFileError, match=str(path)):
        load_catalog(root)
    path.write_text('{"name": "balloons"}')
    with pytest.raises(CorruptFileError, match="list"):
        load_catalog(root)


def test_invalid_entry_and_missing_file(tmp_path: Path) -> None:
    root = _copy_objects(tmp_path, ["balloons", "windex"])
    entries = json.loads((root / "catalog.json").read_text())
    bad = [dict(entries[0], mass=-1.0), entries[1]]
    (root / "catalog.json").write_text(json.dumps(bad))
    with pytest.raises(CorruptFileError, match="'balloons'.*mass"):
        load_catalog(root)
    dup = [entries[0], dict(entries[1], class_id=entries[0]["class_id"])]
    (root / "catalog.json").write_text(json.dumps(dup))
    with pytest.raises(CorruptFileError, match="duplicate class id"):
        load_catalog(root)
    (root / "catalog.json").write_text(json.dumps(entries))
    assert load_catalog(root).names == ("balloons", "windex")
    (root / "windex" / "collision_02.obj").unlink()
    with pytest.raises(AssetFileError, match="collision_02.obj"):
        load_catalog(root)


def _tree_bytes(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_generation_is_deterministic(tmp_path: Path) -> None:
    names = ["hand_weight", "duct_tape", "tissue_box"]
    first = generate_catalog(tmp_path / "a", names)
    generate_catalog(tmp_path / "b", names)
    a, b = _tree_bytes(tmp_path / "a"), _tree_bytes(tmp_path / "b")
    assert len(a) == 1 + 3 * 2 + 3 + 8 + 1
    assert a == b
    assert first.names == ("duct_tape", "hand_weight", "tissue_box")
    assert [m.class_id for m in first] == [10, 16, 37]
    assert not list((tmp_path / "a").rglob(".*tmp*"))


def test_committed_files_match_fresh_generation(tmp_path: Path, entries: list[dict]) -> None:
    names = ["plastic_wine_glass", "avery_binder"]
    fresh = generate_catalog(tmp_path, names)
    committed = {e["name"]: e for e in entries}
    for entry in json.loads((tmp_path / "catalog.json").read_text()):
        assert entry == committed[entry["name"]]
    for m in fresh:
        for path in [m.visual_mesh, *m.collision_meshes]:
            assert path.read_bytes() == (ASSETS / "objects" / m.name / path.name).read_bytes(), path.name
        # Compare pixels, not bytes: PNG compression may differ between OpenCV builds.
        old = cv2.imread(str(ASSETS / "objects" / m.name / "texture.png"))
        np.testing.assert_array_equal(cv2.imread(str(m.texture)), old)


def test_regeneration_removes_stale_parts(tmp_path: Path) -> None:
    generate_catalog(tmp_path, ["balloons"])
    stale = tmp_path / "balloons" / "collision_07.obj"
    stale.write_text("v 0 0 0\n")
    generate_catalog(tmp_path, ["balloons"])
    assert not stale.exists()


def test_generate_unknown_name_writes_nothing(tmp_path: Path) -> None:
    with pytest.raises(UnknownNameError, match="baloons"):
        generate_catalog(tmp_path / "out", ["baloons"])
    assert not (tmp_path / "out").exists()


def test_cli_generate_and_list(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["generate", "--out", str(tmp_path), "--names", "marbles"]) == 0
    assert cli_main(["list", "--root", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "marbles" in out and " 22 " in out
    assert cli_main(["list", "--root", str(tmp_path / "missing")]) == 1
    assert "missing" in capsys.readouterr().err
