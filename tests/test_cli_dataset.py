"""Smoke tests of ``pilepick dataset`` and ``pilepick show`` with tiny sizes."""

from __future__ import annotations

import numpy as np
import pytest
from pycocotools.coco import COCO

from pilepick.cli import main
from pilepick.core.io import read_mask, read_rgb
from pilepick.data.annotations import read_annotations
from pilepick.data.items import read_items

pytestmark = pytest.mark.filterwarnings("ignore:__array__ implementation:DeprecationWarning")


@pytest.fixture(scope="module")
def items_dir(tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("items")
    assert main(["dataset", "items", "--views", "2", "--size", "48", "--out", str(out), "--no-progress"]) == 0
    return out


def test_items_then_synth_then_show(items_dir, tmp_path, capsys):
    items = read_items(items_dir)
    assert len(items.objects) == 40 and all(len(o.views) == 2 for o in items.objects)
    synth = tmp_path / "synth"
    args = ["dataset", "synth", "--num-images", "3", "--out", str(synth), "--items", str(items_dir), "--seed", "1",
            "--no-progress"]
    assert main(args) == 0
    ann = read_annotations(synth / "annotations.json")
    assert len(ann.images) == 3 and ann.info["seed"] == 1
    COCO(str(synth / "annotations.json"))
    assert main(args) == 2 and "already holds" in capsys.readouterr().err
    assert main([*args, "--overwrite", "--authors-augmentation"]) == 0
    assert main(["show", str(synth), "--index", "2", "--out", str(tmp_path / "o.png")]) == 0
    assert read_rgb(tmp_path / "o.png").shape == (240, 320, 3)
    assert main(["show", str(synth), "--index", "3", "--out", str(tmp_path / "o.png")]) == 2
    assert "out of range" in capsys.readouterr().err


def test_sim_then_show(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["dataset", "sim", "--num-scenes", "3", "--num-objects", "3", "--frames-per-scene", "2",
                 "--width", "96", "--height", "72", "--no-depth", "--out", str(out), "--no-progress"]) == 0
    assert "train: 1 piles, 2 images" in capsys.readouterr().out
    for split in ("train", "val", "test"):
        COCO(str(out / split / "annotations.json"))
    assert main(["show", str(out), "--split", "test", "--index", "1", "--out", str(tmp_path / "o.png")]) == 0
    overlay = read_rgb(tmp_path / "o.png")
    image = read_rgb(out / "test" / "images" / "000001.png")
    assert overlay.shape == image.shape and not np.array_equal(overlay, image)
    assert main(["show", str(out), "--out", str(tmp_path / "o.png")]) == 2
    assert "--split" in capsys.readouterr().err


def test_sim_and_items_with_a_class_subset(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["dataset", "sim", "--num-scenes", "3", "--num-objects", "2", "--classes", "windex, balloons",
                 "--width", "96", "--height", "72", "--no-depth", "--out", str(out), "--no-progress"]) == 0
    for split in ("train", "val", "test"):
        ann = read_annotations(out / split / "annotations.json")
        assert [(c.id, c.name) for c in ann.categories] == [(2, "balloons"), (40, "windex")]
        assert {i.category_id for im in ann.images for i in im.instances} <= {2, 40}
    assert main(["dataset", "items", "--views", "1", "--size", "32", "--classes", "balloons", "--out",
                 str(tmp_path / "items"), "--no-progress"]) == 0
    assert [o.name for o in read_items(tmp_path / "items").objects] == ["balloons"]
    assert main(["dataset", "sim", "--num-scenes", "3", "--classes", "balloonz", "--out", str(tmp_path / "x"),
                 "--no-progress"]) == 2
    assert "balloonz" in capsys.readouterr().err


def test_masks_and_items_from_photos(items_dir, tmp_path):
    photos = tmp_path / "photos"
    for name in ("black_fashion_gloves", "windex"):
        for k in range(2):
            (photos / name).mkdir(parents=True, exist_ok=True)
            (photos / name / f"p{k}.png").write_bytes((items_dir / name / f"view_{k}.png").read_bytes())
    assert main(["dataset", "masks", str(photos), "--out", str(tmp_path / "m"), "--method", "threshold",
                 "--no-progress"]) == 0
    assert read_mask(tmp_path / "m" / "windex" / "p1.png").shape == (48, 48)
    assert main(["dataset", "items", "--from-photos", str(photos), "--out", str(tmp_path / "pi"), "--method", "cnn",
                 "--cnn-iterations", "3", "--no-progress"]) == 0
    got = read_items(tmp_path / "pi")
    assert [o.name for o in got.objects] == ["black_fashion_gloves", "windex"]
    assert got.info["mask_source"] == "cnn"


def test_errors_name_the_problem(tmp_path, capsys):
    assert main(["dataset", "synth", "--num-images", "1", "--out", str(tmp_path / "s"),
                 "--items", str(tmp_path / "nope")]) == 2
    assert "nope" in capsys.readouterr().err
    assert main(["dataset", "sim", "--num-scenes", "0", "--out", str(tmp_path / "x")]) == 2
    assert "--num-scenes 0 must be >= 1" in capsys.readouterr().err  # the flag as typed
    assert main(["show", str(tmp_path / "none"), "--out", str(tmp_path / "o.png")]) == 2
    assert "none" in capsys.readouterr().err


def test_items_of_an_external_set_and_synth_source_errors(tmp_path, capsys, small_set):
    from pilepick.data.items import read_items

    out = tmp_path / "items"
    assert main(["dataset", "items", "--objects", str(small_set), "--classes", "soup_can,foam_ball",
                 "--views", "1", "--size", "64", "--out", str(out), "--no-progress"]) == 0
    assert sorted(o.name for o in read_items(out).objects) == ["foam_ball", "soup_can"]
    assert main(["dataset", "synth", "--num-images", "1", "--items", str(out), "--objects", str(small_set),
                 "--out", str(tmp_path / "synth"), "--no-progress"]) == 2
    assert "not both" in capsys.readouterr().err
