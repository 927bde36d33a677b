"""Tests of load_objects: one entry point for the default catalog, a generated catalog and external sets."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from pilepick.assets import Catalog, default_assets_dir, load_catalog, load_objects
from pilepick.assets.demo_set import DEMO_OBJECTS, write_demo_set
from pilepick.core.errors import AssetFileError, InvalidArgumentError


def test_none_and_a_generated_catalog_folder_give_the_catalog() -> None:
    default = load_catalog()
    assert load_objects().names == default.names
    assert load_objects(default_assets_dir()).names == default.names
    assert load_objects(str(default_assets_dir() / "objects")).names == default.names


def test_a_catalog_is_returned_as_it_is() -> None:
    catalog = load_catalog().subset(["balloons", "windex"])
    assert load_objects(catalog) is catalog


def test_other_folders_are_external_sets(tmp_path: Path) -> None:
    write_demo_set(tmp_path / "set", DEMO_OBJECTS[:2])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        objects = load_objects(tmp_path / "set")
    assert isinstance(objects, Catalog) and objects.names == ("cracker_box", "soup_can")
    assert all(m.kind == "external" for m in objects)


def test_bad_sources_name_what_was_expected(tmp_path: Path) -> None:
    with pytest.raises(AssetFileError, match=r"nowhere does not exist; expected an external set"):
        load_objects(tmp_path / "nowhere")
    (tmp_path / "flat").mkdir()
    (tmp_path / "flat" / "thing.obj").write_text("v 0 0 0\n")
    with pytest.raises(AssetFileError, match=r"flat has no object subfolders; expected one subfolder per object"):
        load_objects(tmp_path / "flat")
    with pytest.raises(InvalidArgumentError, match="objects must be a folder"):
        load_objects(42)  # type: ignore[arg-type]


def test_max_texture_size_reaches_an_external_set(tmp_path: Path) -> None:
    import cv2

    write_demo_set(tmp_path / "set", DEMO_OBJECTS[:1])  # 64 x 64 textures
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        small = load_objects(tmp_path / "set", max_texture_size=16)[0]
        full = load_objects(tmp_path / "set")[0]
    assert cv2.imread(str(small.texture)).shape == (16, 16, 3)
    assert full.texture.parent == tmp_path / "set" / DEMO_OBJECTS[0].name  # within the default cap: as it is
