"""Tests of load_external on small obj2mjcf-style folders written by the tests."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import cv2
import mujoco
import numpy as np
import pytest
import trimesh

from pilepick.assets import load_external
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError

BOX = (0.10, 0.06, 0.04)  # metres


def _export(mesh: trimesh.Trimesh, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(str(path))


def _textured_box_obj(folder: Path, extents: tuple[float, float, float]) -> None:
    """A box OBJ with UVs, an MTL with map_Kd and a solid red texture."""
    box = trimesh.creation.box(extents)
    lines = ["mtllib material.mtl", "usemtl skin"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in box.vertices]
    lines += ["vt 0 0", "vt 1 0", "vt 1 1"]
    lines += [f"f {a + 1}/1 {b + 1}/2 {c + 1}/3" for a, b, c in box.faces]
    folder.mkdir(parents=True)
    (folder / "textured.obj").write_text("\n".join(lines) + "\n")
    (folder / "material.mtl").write_text("newmtl skin\nKd 1 1 1\nmap_Kd -s 1 1 1 skin.png\n")
    img = np.zeros((16, 16, 3), np.uint8)
    img[:] = (0, 0, 255)  # BGR red
    cv2.imwrite(str(folder / "skin.png"), img)


@pytest.fixture()
def ext_set(tmp_path: Path) -> Path:
    root = tmp_path / "ext"
    # With two convex collision parts, off-centre and with a mass override.
    offset = np.array([0.2, 0.0, 0.05])
    box = trimesh.creation.box(BOX)
    box.apply_translation(offset)
    _export(box, root / "a_box" / "a_box.obj")
    for k, sx in enumerate((-0.025, 0.025)):
        half = trimesh.creation.box((0.05, 0.06, 0.04))
        half.apply_translation(offset + [sx, 0.0, 0.0])
        _export(half, root / "a_box" / f"a_box_collision_{k}.obj")
    (root / "a_box" / "metadata.json").write_text(json.dumps({"mass": 0.3}))
    # Without collision parts: the hull of the visual mesh is used.
    _export(trimesh.creation.icosphere(subdivisions=2, radius=0.04), root / "b_ball" / "model.obj")
    # Textured through an MTL.
    _textured_box_obj(root / "c_tex", (0.05, 0.05, 0.05))
    _export(trimesh.creation.box((0.05, 0.05, 0.05)), root / "c_tex" / "collision_0.obj")
    return root


def _load(root: Path, **kw: object):  # noqa: ANN202
    with pytest.warns(UserWarning, match="b_ball.*no collision parts.*convex hull"):
        return load_external(root, **kw)


def test_loads_folders_sorted_with_ids(ext_set: Path) -> None:
    cat = _load(ext_set, first_class_id=5)
    assert cat.names == ("a_box", "b_ball", "c_tex")
    assert [m.class_id for m in cat] == [5, 6, 7]
    assert cat.root == ext_set
    assert all(m.kind == "external" for m in cat)


def test_collision_parts_mass_com_inertia(ext_set: Path) -> None:
    box = _load(ext_set).get("a_box")
    assert [p.name for p in box.collision_meshes] == ["a_box_collision_0.obj", "a_box_collision_1.obj"]
    assert not box.collision_is_hull
    assert box.mass == pytest.approx(0.3)  # metadata.json wins over density
    np.testing.assert_allclose(box.size, BOX, atol=1e-9)
    np.testing.assert_allclose(box.com, (0.2, 0.0, 0.05), atol=1e-9)
    x, y, z = BOX
    expected = 0.3 / 12.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])
    np.testing.assert_allclose(box.inertia, expected, rtol=1e-6)


def test_object_without_parts_uses_hull_and_density(ext_set: Path) -> None:
    ball = _load(ext_set, density=1000.0).get("b_ball")
    assert ball.collision_is_hull
    assert ball.collision_meshes == (ball.visual_mesh,)
    assert ball.visual_mesh.name == "model.obj"
    hull_volume = trimesh.load(ball.visual_mesh, force="mesh").convex_hull.volume
    assert ball.mass == pytest.approx(1000.0 * hull_volume)
    assert ball.texture is None
    assert ball.rgba == (0.6, 0.6, 0.6, 1.0)


def test_texture_from_mtl(ext_set: Path) -> None:
    tex = _load(ext_set).get("c_tex")
    assert tex.texture == ext_set / "c_tex" / "skin.png"
    assert tex.rgba == (1.0, 0.0, 0.0, 1.0)
    assert tex.visual_mesh.name == "textured.obj"


def test_mujoco_compiles_external_set(ext_set: Path) -> None:
    cat = _load(ext_set)
    spec = mujoco.MjSpec()
    for m in cat:
        body = spec.worldbody.add_body(name=m.name, ipos=list(m.com))
        body.mass, body.inertia, body.explicitinertial = m.mass, list(m.inertia), True
        body.add_freejoint()
        spec.add_mesh(name=f"{m.name}_vis", file=str(m.visual_mesh))
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{m.name}_vis", contype=0, conaffinity=0)
        for k, path in enumerate(m.collision_meshes):
            spec.add_mesh(name=f"{m.name}_c{k}", file=str(path))
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{m.name}_c{k}")
    assert spec.compile().nbody == 4


def test_visual_preference_and_nested_layout(tmp_path: Path) -> None:
    root = tmp_path / "ext"
    box = trimesh.creation.box((0.05, 0.05, 0.05))
    for name in ("aaa.obj", "visual.obj", "thing_collision_0.obj"):
        _export(box, root / "thing" / name)
    # Google Scanned Objects keep the mesh in meshes/ and the texture elsewhere.
    _export(box, root / "gso" / "meshes" / "model.obj")
    (root / "gso" / "materials" / "textures").mkdir(parents=True)
    cv2.imwrite(str(root / "gso" / "materials" / "textures" / "texture.png"), np.zeros((4, 4, 3), np.uint8))
    with pytest.warns(UserWarning, match="gso"):
        cat = load_external(root)
    assert cat.get("thing").visual_mesh.name == "visual.obj"
    assert cat.get("gso").visual_mesh == root / "gso" / "meshes" / "model.obj"
    assert cat.get("gso").texture == root / "gso" / "materials" / "textures" / "texture.png"


def test_broken_obj_names_the_file(tmp_path: Path) -> None:
    folder = tmp_path / "ext" / "broken"
    folder.mkdir(parents=True)
    bad = folder / "broken.obj"
    bad.write_text("this is not\na mesh at all\n")
    with pytest.raises(CorruptFileError, match=str(bad)):
        load_external(tmp_path / "ext")
    bad.write_bytes(b"\x00\xff\xfe v 1 2 x\nf 1 2 3 4 5\n\x89PNG")
    with pytest.raises(CorruptFileError, match=str(bad)):
        load_external(tmp_path / "ext")


def test_non_utf8_comment_is_tolerated(tmp_path: Path) -> None:
    obj = tmp_path / "ext" / "latin" / "latin.obj"
    obj.parent.mkdir(parents=True)
    body = trimesh.creation.box((0.05, 0.04, 0.03)).export(file_type="obj")
    obj.write_bytes("# caf\xe9 scan\n".encode("latin-1") + body.encode())
    with pytest.warns(UserWarning, match="no collision parts"):
        model = load_external(tmp_path / "ext").get("latin")
    np.testing.assert_allclose(model.size, (0.05, 0.04, 0.03), atol=1e-9)


def test_warning_points_at_the_caller(ext_set: Path) -> None:
    with pytest.warns(UserWarning, match="b_ball") as record:
        load_external(ext_set)
    assert record[0].filename == __file__


def test_broken_collision_part_names_the_file(ext_set: Path) -> None:
    part = ext_set / "a_box" / "a_box_collision_1.obj"
    part.write_text("v 0 0 0\nv 1 0 0\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        with pytest.raises(CorruptFileError, match=str(part)):
            load_external(ext_set)


def test_bad_metadata_is_corrupt(ext_set: Path) -> None:
    meta = ext_set / "a_box" / "metadata.json"
    meta.write_text('{"mass": -2}')
    with pytest.raises(CorruptFileError, match="metadata.json"):
        load_external(ext_set)
    meta.write_text("{mass")
    with pytest.raises(CorruptFileError, match=str(meta)):
        load_external(ext_set)


def test_missing_folder_and_missing_visual(tmp_path: Path) -> None:
    with pytest.raises(AssetFileError, match="nowhere"):
        load_external(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(AssetFileError, match="no object subfolders"):
        load_external(tmp_path / "empty")
    only_parts = tmp_path / "set" / "lonely"
    _export(trimesh.creation.box((0.05, 0.05, 0.05)), only_parts / "lonely_collision_0.obj")
    with pytest.raises(AssetFileError, match="lonely.*no visual mesh"):
        load_external(tmp_path / "set")


def test_bad_arguments(ext_set: Path) -> None:
    with pytest.raises(InvalidArgumentError, match="density"):
        load_external(ext_set, density=0.0)
    with pytest.raises(InvalidArgumentError, match="first_class_id"):
        load_external(ext_set, first_class_id=0)


def test_load_external_lives_in_its_own_module() -> None:
    from pilepick.assets import external

    assert load_external is external.load_external


def test_metadata_density_friction_scale_and_display_name(tmp_path: Path) -> None:
    root = tmp_path / "ext"
    _export(trimesh.creation.box((50.0, 40.0, 30.0)), root / "mm_box" / "mm_box.obj")  # millimetres
    (root / "mm_box" / "metadata.json").write_text(json.dumps(
        {"density": 1000.0, "friction": 0.5, "scale": 0.001, "display_name": "Milli Box"}))
    with pytest.warns(UserWarning, match="without a mass.*Milli Box"):
        model = load_external(root).get("Milli Box")
    np.testing.assert_allclose(model.size, (0.05, 0.04, 0.03), rtol=1e-9)
    assert model.mass == pytest.approx(1000.0 * 0.05 * 0.04 * 0.03)
    assert model.friction == 0.5 and model.scale == 0.001
    from pilepick.sim.scene import build_scene

    scene = build_scene([model])
    geom = scene.instances[0].collision_geoms[0]
    assert scene.model.geom_friction[geom][0] == pytest.approx(0.5)
    verts = scene.model.mesh_vert[scene.model.mesh_vertadr[1]:scene.model.mesh_vertadr[1] + 8]
    assert np.abs(verts).max() < 0.05  # scaled to metres in MuJoCo too


def test_metadata_unknown_key_and_bad_name_are_corrupt(ext_set: Path) -> None:
    meta = ext_set / "a_box" / "metadata.json"
    meta.write_text(json.dumps({"mas": 0.3}))
    with pytest.raises(CorruptFileError, match="unknown keys.*mas"):
        load_external(ext_set)
    meta.write_text(json.dumps({"display_name": "a/b"}))
    with pytest.raises(CorruptFileError, match="display_name"):
        load_external(ext_set)


def test_one_warning_for_the_objects_without_mass(ext_set: Path) -> None:
    with pytest.warns(UserWarning) as record:
        load_external(ext_set)
    mass_warnings = [w for w in record if "without a mass" in str(w.message)]
    assert len(mass_warnings) == 1
    assert "b_ball, c_tex" in str(mass_warnings[0].message) and "a_box" not in str(mass_warnings[0].message)
    assert mass_warnings[0].filename == __file__


def test_hull_vertices_are_capped_in_mujoco(ext_set: Path) -> None:
    from pilepick.sim.scene import build_scene

    def hull_vertices(cap: int | None) -> int:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            ball = load_external(ext_set, max_hull_vertices=cap).get("b_ball")
        model = build_scene([ball]).model
        mesh = model.mesh(f"{ball.name}_{ball.class_id}/col0").id
        return int(model.mesh_graph[model.mesh_graphadr[mesh]])

    assert hull_vertices(None) == 162  # the icosphere's vertices, all on its hull
    assert hull_vertices(20) == 20
    with pytest.raises(InvalidArgumentError, match="max_hull_vertices"):
        load_external(ext_set, max_hull_vertices=3)


def test_folder_without_obj_files_names_it(tmp_path: Path) -> None:
    (tmp_path / "ext" / "empty_obj").mkdir(parents=True)
    (tmp_path / "ext" / "empty_obj" / "notes.txt").write_text("nothing here")
    with pytest.raises(AssetFileError, match=r"empty_obj has no OBJ files; expected"):
        load_external(tmp_path / "ext")


def test_missing_texture_names_the_folder_and_file(ext_set: Path) -> None:
    (ext_set / "c_tex" / "skin.png").unlink()
    with pytest.raises(AssetFileError, match=r"c_tex.*skin\.png.*missing"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            load_external(ext_set)
    (ext_set / "c_tex" / "material.mtl").unlink()
    with pytest.raises(AssetFileError, match=r"c_tex.*material\.mtl.*missing"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            load_external(ext_set)


def test_two_objects_with_one_name_are_an_error(ext_set: Path) -> None:
    (ext_set / "b_ball" / "metadata.json").write_text(json.dumps({"display_name": "A_Box"}))
    with pytest.raises(CorruptFileError, match=r"'a_box' and 'b_ball' have the same name 'A_Box'"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            load_external(ext_set)


@pytest.mark.parametrize("key, value", [("friction", 1e9), ("friction", 0.001), ("mass", 500.0), ("mass", 1e-6),
                                        ("density", 1e6), ("scale", 1000.0)])
def test_metadata_outside_its_physical_range_names_the_file_key_and_range(ext_set: Path, key: str,
                                                                          value: float) -> None:
    meta = ext_set / "a_box" / "metadata.json"
    meta.write_text(json.dumps({key: value}))
    with pytest.raises(CorruptFileError, match=rf"{meta}: '{key}' {value!r} is outside the physical range \["):
        load_external(ext_set)


def test_metadata_at_the_ends_of_its_ranges_loads(ext_set: Path) -> None:
    from pilepick.assets.external import METADATA_RANGES

    for key in ("friction", "mass"):
        for value in METADATA_RANGES[key][:2]:
            (ext_set / "a_box" / "metadata.json").write_text(json.dumps({key: value}))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                load_external(ext_set)


@pytest.mark.parametrize("bad", ["nan", "inf", "-Infinity", "1e999"])
def test_a_non_finite_vertex_is_named_with_its_line(tmp_path: Path, bad: str) -> None:
    obj = tmp_path / "ext" / "spiky" / "spiky.obj"
    obj.parent.mkdir(parents=True)
    obj.write_text(f"# scan\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 {bad} 1\nv 0 0 1\nf 1 2 3\nf 1 2 5\nf 1 3 5\nf 2 3 5\n")
    with pytest.raises(CorruptFileError) as info:
        load_external(tmp_path / "ext")
    message = str(info.value)
    assert "\n" not in message
    assert f"{obj}: vertex 4 (line 5: 'v 0 {bad} 1') does not have three finite coordinates" in message


@pytest.mark.parametrize("text, problem", [
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "no usable convex hull"),  # 3 points: qhull's long report
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n", "encloses no volume"),  # flat
    ("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\n", "encloses no volume"),  # on a line
])
def test_a_degenerate_mesh_is_one_line_naming_the_file(tmp_path: Path, capfd: pytest.CaptureFixture,
                                                       text: str, problem: str) -> None:
    obj = tmp_path / "ext" / "flat" / "flat.obj"
    obj.parent.mkdir(parents=True)
    obj.write_text(text)
    with pytest.raises(CorruptFileError, match=problem) as info:
        load_external(tmp_path / "ext")
    assert str(obj) in str(info.value) and "\n" not in str(info.value)
    out, err = capfd.readouterr()
    assert "qhull" not in out.lower() + err.lower() and "RuntimeWarning" not in err


def test_one_collision_warning_for_the_whole_set_at_the_users_line(tmp_path: Path) -> None:
    root = tmp_path / "ext"
    for k in range(5):
        _export(trimesh.creation.box((0.05, 0.04, 0.03)), root / f"obj{k}" / f"obj{k}.obj")
        (root / f"obj{k}" / "metadata.json").write_text('{"mass": 0.1}')
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        load_external(root)
    assert len(record) == 1
    assert "obj0, obj1, obj2, obj3, obj4 have no collision parts" in str(record[0].message)
    assert record[0].filename == __file__


def test_the_warning_points_at_the_users_line_through_the_env_and_pile(tmp_path: Path) -> None:
    """Loaded by pilepick on the user's behalf (make_pile, the env, gymnasium.make), the warning
    names the user's line, not pilepick's or gymnasium's."""
    import gymnasium as gym

    import pilepick  # noqa: F401  (registers PilePick-v0)
    from pilepick.env import PilePickEnv
    from pilepick.sim.pile import make_pile

    root = tmp_path / "ext"
    for k in range(3):
        _export(trimesh.creation.box((0.05, 0.04, 0.03)), root / f"obj{k}" / f"obj{k}.obj")
        (root / f"obj{k}" / "metadata.json").write_text('{"mass": 0.1}')
    for make in (lambda: make_pile(0, 2, objects=root),
                 lambda: PilePickEnv(objects=root, robot="floating"),
                 lambda: gym.make("PilePick-v0", objects=str(root), robot="floating")):
        with warnings.catch_warnings(record=True) as record:
            warnings.simplefilter("always")
            make()
        assert [w.filename for w in record] == [__file__], [(w.filename, str(w.message)) for w in record]


def test_size_warning_is_one_for_the_set(tmp_path: Path) -> None:
    root = tmp_path / "ext"
    for name in ("huge", "tiny"):
        size = 2.0 if name == "huge" else 0.002
        _export(trimesh.creation.box((size, size, size)), root / name / f"{name}.obj")
        _export(trimesh.creation.box((size, size, size)), root / name / "collision_0.obj")
        (root / name / "metadata.json").write_text('{"mass": 0.1}')
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        load_external(root)
    assert len(record) == 1
    assert "huge (2 m), tiny (0.002 m)" in str(record[0].message) and "check the units" in str(record[0].message)


@pytest.mark.parametrize("value", [0, -5, 2.5, True, "1024"])
def test_bad_max_texture_size(ext_set: Path, value: object) -> None:
    with pytest.raises(InvalidArgumentError, match="max_texture_size"):
        load_external(ext_set, max_texture_size=value)
