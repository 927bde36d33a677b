"""Tests for pilepick.data.items."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pilepick.assets import Catalog
from pilepick.core.io import read_mask, write_mask, write_rgb
from pilepick.data.items import ItemsConfig, items_from_photos, read_items, render_items, write_items
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError

NAMES = ["avery_binder", "black_fashion_gloves", "duct_tape", "toilet_brush"]
CONFIG = ItemsConfig(views=3, size=96, seed=4)


@pytest.fixture(scope="module")
def items(catalog: Catalog):
    return render_items(catalog.subset(NAMES), CONFIG)


def test_every_object_has_its_views_with_masks_on_a_dark_background(items):
    assert [o.name for o in items.objects] == NAMES
    for obj in items.objects:
        assert len(obj.views) == 3
        for view in obj.views:
            assert view.rgb.shape == (96, 96, 3) and view.rgb.dtype == np.uint8
            assert view.mask.shape == (96, 96) and view.mask.dtype == bool
            assert 0.02 < view.mask.mean() < 0.6  # the object fills a good part, never the whole view
            assert not view.mask[0].any() and not view.mask[-1].any()
            assert view.px_per_m > 0
            # the backdrop is dark (a dim cloth plus noise), never object-bright
            assert np.percentile(view.rgb[~view.mask].max(axis=1), 99) < 40
    # lights and poses vary from view to view
    binder = items.objects[0]
    assert len({round(v.meta["key_light"], 3) for v in binder.views}) == 3
    assert not np.array_equal(binder.views[0].mask, binder.views[1].mask)


def test_flat_objects_are_shown_face_up_not_edge_on(items):
    binder = items.objects[0]  # 0.26 x 0.235 x 0.04 m
    areas = [v.mask.sum() for v in binder.views]
    assert min(areas) > 0.6 * max(areas)


def test_rendering_is_deterministic(catalog: Catalog):
    subset = catalog.subset(["duct_tape"])
    a, b = render_items(subset, CONFIG), render_items(subset, CONFIG)
    for va, vb in zip(a.objects[0].views, b.objects[0].views):
        np.testing.assert_array_equal(va.rgb, vb.rgb)
        np.testing.assert_array_equal(va.mask, vb.mask)
    other = render_items(subset, ItemsConfig(views=3, size=96, seed=5))
    assert not np.array_equal(a.objects[0].views[0].rgb, other.objects[0].views[0].rgb)


def test_write_and_read_back(items, tmp_path):
    index = write_items(tmp_path, items)
    assert index == tmp_path / "items.json"
    for name in NAMES:
        for k in range(3):
            assert (tmp_path / name / f"view_{k}.png").is_file() and (tmp_path / name / f"mask_{k}.png").is_file()
    import cv2

    raw = cv2.imread(str(tmp_path / NAMES[0] / "mask_0.png"), cv2.IMREAD_UNCHANGED)
    assert raw.dtype == np.uint8 and set(np.unique(raw)) == {0, 255}
    back = read_items(tmp_path)
    assert [(o.name, o.class_id) for o in back.objects] == [(o.name, o.class_id) for o in items.objects]
    for o, p in zip(items.objects, back.objects):
        for v, w in zip(o.views, p.views):
            np.testing.assert_array_equal(v.rgb, w.rgb)
            np.testing.assert_array_equal(v.mask, w.mask)
            assert w.px_per_m == pytest.approx(v.px_per_m)
    assert back.info["mask_source"] == "sim"


def test_read_errors_name_the_file(items, tmp_path):
    with pytest.raises(AssetFileError, match="items.json"):
        read_items(tmp_path / "nothing")
    write_items(tmp_path, items)
    (tmp_path / NAMES[1] / "mask_2.png").unlink()
    with pytest.raises(AssetFileError, match="mask_2.png"):
        read_items(tmp_path)
    write_mask(tmp_path / NAMES[1] / "mask_2.png", np.zeros((10, 10), bool))
    with pytest.raises(CorruptFileError, match="mask_2.png"):
        read_items(tmp_path)
    (tmp_path / NAMES[0] / "view_0.png").write_bytes(b"not a png")
    with pytest.raises(CorruptFileError, match="view_0.png"):
        read_items(tmp_path)
    (tmp_path / "items.json").write_text("{broken")
    with pytest.raises(CorruptFileError, match="items.json"):
        read_items(tmp_path)
    (tmp_path / "items.json").write_text(json.dumps({"objects": [{"name": "x", "class_id": 0, "views": []}]}))
    with pytest.raises(CorruptFileError, match="class_id"):
        read_items(tmp_path)


def test_mask_files(tmp_path):
    mask = np.zeros((5, 7), bool)
    mask[1:3, 2:6] = True
    write_mask(tmp_path / "m.png", mask)
    np.testing.assert_array_equal(read_mask(tmp_path / "m.png"), mask)
    write_rgb(tmp_path / "rgb.png", np.zeros((5, 7, 3), np.uint8))
    with pytest.raises(CorruptFileError, match="rgb.png"):
        read_mask(tmp_path / "rgb.png")
    with pytest.raises(InvalidArgumentError, match=".png"):
        write_mask(tmp_path / "m.jpg", mask)


def test_items_from_photos(items, tmp_path):
    for obj in items.objects[:2]:
        for k, view in enumerate(obj.views):
            write_rgb(tmp_path / "photos" / obj.name / f"shot{k}.png", view.rgb)
    got = items_from_photos(tmp_path / "photos", method="threshold")
    assert [(o.name, o.class_id) for o in got.objects] == [(NAMES[0], 1), (NAMES[1], 2)]
    assert all(v.px_per_m is None and v.meta["mask_source"] == "threshold" for o in got.objects for v in o.views)
    assert got.objects[0].views[0].mask.sum() == pytest.approx(items.objects[0].views[0].mask.sum(), rel=0.1)
    with pytest.raises(AssetFileError, match="empty"):
        (tmp_path / "empty").mkdir()
        items_from_photos(tmp_path / "empty", method="threshold")


def test_bad_configs_are_rejected(catalog: Catalog):
    with pytest.raises(InvalidArgumentError, match="views"):
        ItemsConfig(views=0)
    with pytest.raises(InvalidArgumentError, match="key_intensity"):
        ItemsConfig(key_intensity=(0.9, 0.1))
    with pytest.raises(InvalidArgumentError, match="unique"):
        render_items([catalog[0], catalog[0]], CONFIG)
