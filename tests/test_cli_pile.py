from __future__ import annotations

import numpy as np
from pycocotools.coco import COCO

from pilepick.cli import main
from pilepick.core.io import read_depth, read_rgb
from pilepick.data.annotations import read_annotations


def test_pile_command_writes_a_readable_scene(tmp_path, capsys):
    out = tmp_path / "pile"
    assert main(["pile", "--seed", "0", "--num-objects", "12", "--out", str(out)]) == 0
    for name in ("rgb.png", "depth.png", "annotations.json", "overlay.png"):
        assert (out / name).is_file(), name
    table = capsys.readouterr().out
    assert "occluded by" in table and "rests on" in table

    ann = read_annotations(out / "annotations.json")
    (image,) = ann.images
    assert 1 <= len(image.instances) <= 12
    rgb, depth = read_rgb(out / "rgb.png"), read_depth(out / "depth.png")
    assert rgb.shape == (image.height, image.width, 3)
    assert depth.shape == (image.height, image.width) and 0.3 < float(np.median(depth)) < 1.5

    coco = COCO(str(out / "annotations.json"))
    for inst in image.instances:
        np.testing.assert_array_equal(coco.annToMask(coco.anns[inst.id]).astype(bool), inst.amodal)
        assert set(inst.occluded_by) <= {i.id for i in image.instances}


def test_pile_command_reports_bad_arguments(tmp_path, capsys):
    assert main(["pile", "--num-objects", "0", "--out", str(tmp_path)]) == 2
    assert "--num-objects 0 must be >= 1" in capsys.readouterr().err  # the flag as typed
    assert main(["pile", "--classes", "unicorn", "--out", str(tmp_path)]) == 2
    assert "unicorn" in capsys.readouterr().err


def test_pile_of_an_external_set_with_duplicates(tmp_path, capsys, small_set):
    out = tmp_path / "ext"
    assert main(["pile", "--objects", str(small_set), "--allow-duplicates", "--num-objects", "5",
                 "--width", "160", "--height", "120", "--out", str(out)]) == 0
    ann = read_annotations(out / "annotations.json")
    assert {c.name for c in ann.categories} == {"foam_ball", "iron_block", "soup_can"}
    assert len(ann.images[0].instances) <= 5
    # --assets is an alias of --objects; without --allow-duplicates 5 objects do not fit 3 classes.
    assert main(["pile", "--assets", str(small_set), "--num-objects", "5", "--out", str(out)]) == 2
    assert "exceeds the 3 classes" in capsys.readouterr().err


def test_pile_objects_folder_errors_name_the_folder(tmp_path, capsys):
    assert main(["pile", "--objects", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "missing does not exist; expected an external set" in err and "pilepick.assets generate" not in err


def test_a_full_disk_names_the_output_and_leaves_no_partial_pile(tmp_path, capsys, monkeypatch):
    import errno
    import os

    real_fsync, calls = os.fsync, []

    def fsync(fd):  # the second file written fails as on a full disk (the writer names the file)
        calls.append(fd)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    out = tmp_path / "pile"
    assert main(["pile", "--num-objects", "3", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"pilepick pile: error: No space left on device: {out}{os.sep}" in err and "Traceback" not in err  # the file
    assert len(calls) == 2 and not out.exists()  # neither the first file nor the hidden staging folder is left
    monkeypatch.setattr(os, "fsync", real_fsync)
    out.mkdir()
    (out / "notes.txt").write_text("mine")  # an existing folder keeps its files, and gets the pile's
    assert main(["pile", "--num-objects", "3", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["annotations.json", "depth.png", "notes.txt", "overlay.png",
                                                    "rgb.png"]
