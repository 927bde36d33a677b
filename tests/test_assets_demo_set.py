"""Tests of the generated scanned-like demo set (obj2mjcf layout, written with trimesh)."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import pytest
import trimesh

from pilepick.assets import load_external
from pilepick.assets.demo_set import DEMO_OBJECTS, DemoObject, write_demo_set
from pilepick.core.errors import InvalidArgumentError


def _files(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_layout_texture_metadata_and_dense_hulls(tmp_path: Path) -> None:
    root = write_demo_set(tmp_path / "set")
    assert sorted(p.name for p in root.iterdir()) == sorted(o.name for o in DEMO_OBJECTS)
    assert json.loads((root / "soup_can" / "metadata.json").read_text()) == {"mass": 0.35}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        catalog = load_external(root)
    for obj in DEMO_OBJECTS:
        model = catalog.get(obj.name)
        assert model.texture is not None and model.texture.suffix == ".png"
        assert model.mass == pytest.approx(obj.mass)
    assert catalog.get("dumbbell").num_parts == 2 and not catalog.get("dumbbell").collision_is_hull
    assert catalog.get("bottle").friction == 0.6
    hull = trimesh.load(catalog.get("foam_ball").visual_mesh, force="mesh").convex_hull
    assert len(hull.vertices) > 300  # like a scan's, far above the catalog's 12-160


def test_same_seed_same_files(tmp_path: Path) -> None:
    a = _files(write_demo_set(tmp_path / "a", DEMO_OBJECTS[:2], seed=3))
    assert a == _files(write_demo_set(tmp_path / "b", DEMO_OBJECTS[:2], seed=3))
    assert a != _files(write_demo_set(tmp_path / "c", DEMO_OBJECTS[:2], seed=4))


def test_bad_objects(tmp_path: Path) -> None:
    with pytest.raises(InvalidArgumentError, match="at least one"):
        write_demo_set(tmp_path / "x", ())
    with pytest.raises(InvalidArgumentError, match="unknown demo shape 'cone'"):
        write_demo_set(tmp_path / "x", (DemoObject("c", "cone", (0.1,), None, (0, 0, 0)),))
