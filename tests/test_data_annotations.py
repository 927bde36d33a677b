"""Tests for pilepick.data.annotations: the on-disk format's one writer and one reader."""

from __future__ import annotations

import contextlib
import io
import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pycocotools import mask as mask_utils
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

from pilepick.core.io import write_rgb
from pilepick.data.annotations import (annotations_to_coco, assign_ids, read_annotation_index, read_annotations,
                                       write_annotations)
from pilepick.data.records import AnnotationSet, Category, ImageRecord, InstanceRecord
from pilepick.data.rle import encode_rle
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError

H, W = 24, 32
ALL_ON = encode_rle(np.ones((H, W), bool))

# pycocotools' own decode (used here only to cross-check) trips a NumPy 2 deprecation.
pytestmark = pytest.mark.filterwarnings("ignore:__array__ implementation:DeprecationWarning")


def _rect(r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
    mask = np.zeros((H, W), bool)
    mask[r0:r1, c0:c1] = True
    return mask


def _instance(
    amodal: np.ndarray, visible: np.ndarray, category_id: int = 1, **kwargs: object
) -> InstanceRecord:
    return InstanceRecord.from_amodal(category_id, amodal, visible, **kwargs)


def _sample(with_ids: bool = True) -> AnnotationSet:
    a = _rect(2, 12, 2, 12)
    b = _rect(6, 18, 8, 20)
    c = _rect(0, 5, 25, 30)
    image1 = ImageRecord(
        file_name="rgb/000000.png",
        width=W,
        height=H,
        depth_file="depth/000000.png",
        id=10 if with_ids else None,
        extra={"seed": 3, "split": "train", "camera": {"fovy": 45.0, "pos": [0.0, 0.1, 1.2]}},
        instances=[
            _instance(
                a,
                a,
                id=5 if with_ids else None,
                extra={"pose": [0.1, 0.2, 0.3, 1.0, 0, 0, 0], "instance": 0},
            ),
            _instance(b, b & ~a, category_id=2, id=7 if with_ids else None,
                      occluded_by=[5] if with_ids else [], extra={"instance": 1}),
        ],
    )
    image2 = ImageRecord(
        file_name="rgb/000001.png",
        width=W,
        height=H,
        id=11 if with_ids else None,
        instances=[_instance(c, np.zeros((H, W), bool), id=8 if with_ids else None)],
    )
    empty_image = ImageRecord("rgb/000002.png", W, H, id=12 if with_ids else None)
    return AnnotationSet(
        images=[image1, image2, empty_image],
        categories=[Category(1, "cup"), Category(2, "box", "container")],
        info={"description": "test", "version": 1},
    )


# --- ids ---------------------------------------------------------------------------------------


def test_assign_ids_fills_gaps_without_mutating() -> None:
    sample = _sample(with_ids=False)
    sample.images[1].instances[0] = replace(sample.images[1].instances[0], id=1)
    assigned = assign_ids(sample)
    assert [im.id for im in assigned.images] == [1, 2, 3]
    assert [inst.id for im in assigned.images for inst in im.instances] == [2, 3, 1]
    assert sample.images[0].id is None and sample.images[0].instances[0].id is None


# --- annotation files ------------------------------------------------------------------------


def test_round_trip(tmp_path: Path) -> None:
    sample = _sample()
    path = tmp_path / "annotations.json"
    write_annotations(path, sample)
    loaded = read_annotations(str(path))
    assert loaded.root == tmp_path.resolve()
    assert loaded.images == sample.images
    assert loaded.categories == sample.categories
    assert loaded.info == sample.info
    inst = loaded.images[0].instances[1]
    assert inst.amodal.dtype == np.bool_ and inst.amodal.shape == (H, W)
    assert inst.occluded_by == [5] and inst.extra == {"instance": 1}
    assert loaded.image_path(loaded.images[0]) == tmp_path.resolve() / "rgb/000000.png"
    assert loaded.depth_path(loaded.images[1]) is None


def test_the_index_decodes_each_image_as_the_reader_does(tmp_path: Path) -> None:
    sample = _sample()
    path = tmp_path / "annotations.json"
    write_annotations(path, sample)
    index = read_annotation_index(path)
    eager = read_annotations(path)
    assert len(index) == len(eager.images) == 3 and any(image.instances for image in eager.images)
    assert all(image.instances == [] for image in index.annotations.images)  # the masks stay RLE
    assert [index.record(k) for k in range(3)] == eager.images
    assert index.annotations.root == eager.root and index.annotations.categories == eager.categories
    assert index.record(0).instances is not index.record(0).instances  # decoded anew on each call


def test_round_trip_assigns_ids_and_keeps_scores(tmp_path: Path) -> None:
    sample = _sample(with_ids=False)
    sample.images[0].instances[0] = replace(sample.images[0].instances[0], score=0.25)
    sample.images[0].instances[0].extra["weights"] = np.array([1.5, 2.5])  # numpy -> list
    path = tmp_path / "pred.json"
    write_annotations(path, sample)
    loaded = read_annotations(path)
    assert [im.id for im in loaded.images] == [1, 2, 3]
    assert [i.id for im in loaded.images for i in im.instances] == [1, 2, 3]
    first = loaded.images[0].instances[0]
    assert first.score == 0.25 and loaded.images[0].instances[1].score is None
    assert first.extra["weights"] == [1.5, 2.5]


def test_json_layout(tmp_path: Path) -> None:
    path = tmp_path / "a.json"
    write_annotations(path, _sample())
    data = json.loads(path.read_text())
    assert set(data) == {"info", "images", "annotations", "categories"}
    image = data["images"][0]
    assert image["id"] == 10 and image["depth_file"] == "depth/000000.png" and image["seed"] == 3
    ann = data["annotations"][1]
    assert ann["id"] == 7 and ann["image_id"] == 10 and ann["category_id"] == 2
    assert ann["area"] == 144 and ann["visible_area"] == 144 - 24
    assert ann["bbox"] == [8.0, 6.0, 12.0, 12.0]
    assert ann["occlusion_ratio"] == pytest.approx(24 / 144)
    assert ann["occluded_by"] == [5] and ann["iscrowd"] == 0 and ann["instance"] == 1
    assert "score" not in ann
    assert isinstance(ann["segmentation"]["counts"], str)
    assert data["categories"][1] == {"id": 2, "name": "box", "supercategory": "container"}


def test_pycocotools_reads_the_file(tmp_path: Path) -> None:
    sample = _sample()
    path = tmp_path / "gt.json"
    write_annotations(path, sample)
    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO(str(path))
    assert sorted(gt.getImgIds()) == [10, 11, 12]
    for image in sample.images:
        for inst in image.instances:
            assert np.array_equal(gt.annToMask(gt.anns[inst.id]).astype(bool), inst.amodal)
    amodal = sample.images[0].instances[1].amodal
    assert gt.anns[7]["bbox"] == list(mask_utils.toBbox(encode_rle(amodal)))


def test_cocoeval_on_itself_gives_ap_one(tmp_path: Path) -> None:
    path = tmp_path / "gt.json"
    write_annotations(path, _sample())
    data = json.loads(path.read_text())
    results = [
        {"image_id": a["image_id"], "category_id": a["category_id"],
         "segmentation": a["segmentation"], "score": 0.9}
        for a in data["annotations"]
    ]
    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO(str(path))
        dt = gt.loadRes(results)
        evaluator = COCOeval(gt, dt, "segm")
        evaluator.evaluate()
        evaluator.accumulate()
        evaluator.summarize()
    assert evaluator.stats[0] == pytest.approx(1.0)  # AP@[.5:.95]
    assert evaluator.stats[1] == pytest.approx(1.0)  # AP@.5


def test_in_memory_coco_dict_works_with_pycocotools() -> None:
    gt = COCO()
    gt.dataset = annotations_to_coco(_sample(with_ids=False))
    with contextlib.redirect_stdout(io.StringIO()):
        gt.createIndex()
    assert len(gt.anns) == 3


def test_failing_write_leaves_old_file_intact(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "a.json"
    write_annotations(path, _sample())
    before = path.read_bytes()

    bad = _sample()
    bad.images[0].instances[0].extra["oops"] = object()
    with pytest.raises(InvalidArgumentError, match="not JSON-serialisable"):
        write_annotations(path, bad)
    assert path.read_bytes() == before

    def broken_replace(src: object, dst: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        write_annotations(path, _sample(with_ids=False))
    with pytest.raises(OSError, match="disk full"):
        write_rgb(tmp_path / "a.png", np.zeros((2, 2, 3), np.uint8))
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]  # no temporary files left


def test_written_file_permissions_follow_umask(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        write_annotations(tmp_path / "a.json", _sample())
    finally:
        os.umask(old)
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == 0o644


def test_writer_creates_parent_folders(tmp_path: Path) -> None:
    path = tmp_path / "x" / "y" / "a.json"
    write_annotations(path, _sample())
    assert read_annotations(path).images[0].id == 10


# --- writer validation -----------------------------------------------------------------------


def _swap(sample: AnnotationSet, image: int, k: int, **changes: object) -> None:
    """Replace instance ``k`` of image ``image`` by a copy with ``changes`` (records are frozen)."""
    instances = sample.images[image].instances
    instances[k] = replace(instances[k], **changes)  # type: ignore[arg-type]


def _mutated(change: object) -> AnnotationSet:
    sample = _sample()
    change(sample)  # type: ignore[operator]
    return sample


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda s: _swap(s, 0, 1, visible=np.zeros((H, W + 1), bool), occluded=np.zeros((H, W + 1), bool)),
         r"images\[0\].*instance 1.*amodal.*\(24, 33\).*\(24, 32\)"),
        # Records hold visible + occluded masks, so a visible mask outside the amodal one can only
        # come from the file's convention: from_amodal (and the reader) reject it.
        (lambda s: s.images[0].instances.__setitem__(1, _instance(s.images[0].instances[1].amodal,
                                                                  _rect(0, 24, 0, 32), id=7)),
         r"visible mask has \d+ pixels outside the amodal"),
        (lambda s: _swap(s, 0, 0, visible=np.zeros((H, W), np.float32)),
         "dtype float32"),
        (lambda s: _swap(s, 1, 0, id=5), "repeats annotation id 5"),
        (lambda s: setattr(s.images[1], "id", 10), "repeats image id 10"),
        (lambda s: setattr(s.images[1], "id", 0), r"images\[1\].id.*positive int, got 0"),
        (lambda s: _swap(s, 1, 0, class_id=9), "category_id 9"),
        (lambda s: s.categories.append(Category(1, "again")), "repeats category id 1"),
        (lambda s: _swap(s, 1, 0, occluded_by=[5]),
         "occluder|occluded_by id 5 is not an annotation of the same image"),
        (lambda s: _swap(s, 1, 0, occluded_by=[8]), "its own id 8"),
        (lambda s: _swap(s, 1, 0, score=float("nan")), "finite"),
        (lambda s: _swap(s, 1, 0, score="high"), "score"),
        (lambda s: s.images[1].instances[0].extra.update(area=3), "'area' collides"),
        (lambda s: s.images[1].extra.update(width=3), "'width' collides"),
        (lambda s: setattr(s.images[1], "width", 0), r"images\[1\].width.*got 0"),
        (lambda s: setattr(s.images[1], "file_name", ""), "file_name"),
        (lambda s: setattr(s, "info", {"x": float("inf")}), "info is not JSON"),
    ],
)
def test_writer_rejects_invalid_sets(tmp_path: Path, change: object, match: str) -> None:
    path = tmp_path / "a.json"
    with pytest.raises(InvalidArgumentError, match=match):
        write_annotations(path, _mutated(change))
    assert not path.exists()


# --- reader errors ---------------------------------------------------------------------------


def test_reader_missing_file(tmp_path: Path) -> None:
    with pytest.raises(AssetFileError, match="nope.json"):
        read_annotations(tmp_path / "nope.json")


def test_reader_invalid_json(tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    path.write_text('{"images": [')
    with pytest.raises(CorruptFileError, match="bad.json.*not valid JSON"):
        read_annotations(path)


def _corrupt(tmp_path: Path, change: object) -> Path:
    path = tmp_path / "a.json"
    write_annotations(path, _sample())
    data = json.loads(path.read_text())
    change(data)  # type: ignore[operator]
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda d: d.pop("images"), "top level has no 'images'"),
        (lambda d: d.__setitem__("annotations", {}), "annotations is .*expected a list"),
        (lambda d: d["annotations"][2].pop("visible_mask"),
         r"annotations\[2\] has no 'visible_mask'"),
        (lambda d: d["annotations"][0].pop("segmentation"),
         r"annotations\[0\] has no 'segmentation'"),
        (lambda d: d["annotations"][1].__setitem__("id", "7"), r"annotations\[1\].id is '7'"),
        (lambda d: d["annotations"][1].__setitem__("id", 5), "repeats annotation id 5"),
        (lambda d: d["annotations"][1].__setitem__("image_id", 99), "image_id 99"),
        (lambda d: d["annotations"][1].__setitem__("category_id", 99), "category_id 99"),
        (lambda d: d["annotations"][1].__setitem__("occluded_by", [8]), "occluder 8"),
        (lambda d: d["annotations"][1].__setitem__("occluded_by", "5"), "occluded_by"),
        (lambda d: d["annotations"][1].__setitem__("score", "x"), "score"),
        (lambda d: d["annotations"][1]["visible_mask"].__setitem__("counts", "zz"),
         r"annotations\[1\].visible_mask.*outside"),
        (lambda d: d["annotations"][1]["segmentation"].__setitem__("size", [3, 3]),
         r"annotations\[1\].segmentation.*\[3, 3\]"),
        (lambda d: d["annotations"][0].__setitem__("visible_mask", ALL_ON),
         r"annotations\[0\] has \d+ visible pixels outside"),
        (lambda d: d["images"][0].pop("width"), r"images\[0\] has no 'width'"),
        (lambda d: d["images"][0].__setitem__("height", True), r"images\[0\].height is True"),
        (lambda d: d["images"][0].__setitem__("depth_file", 3), "depth_file"),
        (lambda d: d["images"][1].__setitem__("id", 10), "repeats image id 10"),
        (lambda d: d["categories"][0].pop("name"), r"categories\[0\] has no 'name'"),
        (lambda d: d.__setitem__("info", []), "'info'"),
    ],
)
@pytest.mark.parametrize("reader", [read_annotations, read_annotation_index])
def test_reader_rejects_corrupt_files(tmp_path: Path, change: object, match: str, reader) -> None:
    path = _corrupt(tmp_path, change)
    with pytest.raises(CorruptFileError, match=match) as info:
        reader(path)
    assert "a.json" in str(info.value)


def test_reader_rejects_non_object_top_level(tmp_path: Path) -> None:
    path = tmp_path / "list.json"
    path.write_text("[]")
    with pytest.raises(CorruptFileError, match="list.json.*top level is a list"):
        read_annotations(path)
