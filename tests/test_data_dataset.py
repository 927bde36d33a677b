"""Tests for pilepick.data.dataset."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from pilepick.data import dataset as dataset_mod
from pilepick.core.io import write_rgb
from pilepick.data.annotations import write_annotations
from pilepick.data.records import AnnotationSet, Category, ImageRecord, InstanceRecord
from pilepick.data.dataset import (PileDataset, RandomHorizontalFlip, SyntheticPileDataset, collate_fn,
                                   resolve_annotations)
from pilepick.data.items import ItemObject, ItemSet, ItemView
from pilepick.data.synthesis import BinView, SynthConfig, Synthesizer
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError

H, W = 24, 32


def _rect(r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
    mask = np.zeros((H, W), bool)
    mask[r0:r1, c0:c1] = True
    return mask


def write_split(folder: Path, n_images: int = 2) -> Path:
    """A tiny annotation file: per image a box partly under a second box."""
    images = []
    for k in range(n_images):
        lower, upper = _rect(2, 14, 3, 20), _rect(8, 20, 12 + k, 28)
        rgb = np.zeros((H, W, 3), np.uint8)
        rgb[lower] = (200, 0, 0)
        rgb[upper] = (0, 200, 0)
        write_rgb(folder / f"images/{k}.png", rgb)
        images.append(ImageRecord(f"images/{k}.png", W, H, id=k + 1, instances=[
            InstanceRecord.from_amodal(1, lower, lower & ~upper, id=2 * k + 1, occluded_by=[2 * k + 2]),
            InstanceRecord.from_amodal(2, upper, upper, id=2 * k + 2)]))
    path = folder / "annotations.json"
    write_annotations(path, AnnotationSet(images, [Category(1, "red"), Category(2, "green")]))
    return path


@pytest.fixture()
def root(tmp_path: Path) -> Path:
    for split in ("train", "test"):
        write_split(tmp_path / split)
    return tmp_path


def test_samples_have_the_documented_format(root):
    ds = PileDataset(root, split="train")
    assert len(ds) == 2
    image, target = ds[1]
    assert image.shape == (3, H, W) and image.dtype == torch.float32
    assert 0.0 <= float(image.min()) and float(image.max()) <= 1.0
    assert torch.allclose(image[:, 5, 5], torch.tensor([200 / 255, 0.0, 0.0]))
    assert target["image_id"] == 2
    assert target["labels"].tolist() == [1, 2] and target["labels"].dtype == torch.int64
    # amodal boxes, xyxy in pixel-edge coordinates
    assert target["boxes"].dtype == torch.float32
    assert target["boxes"].tolist() == [[3, 2, 20, 14], [13, 8, 28, 20]]
    vis, occ = target["visible_masks"], target["occluded_masks"]
    assert vis.shape == occ.shape == (2, H, W) and vis.dtype == occ.dtype == torch.uint8
    assert not (vis[0] & occ[0]).any()
    assert occ[0].sum() == int((_rect(2, 14, 3, 20) & _rect(8, 20, 13, 28)).sum()) and occ[1].sum() == 0
    assert ds.class_names == {1: "red", 2: "green"}


def test_records_are_decoded_per_sample_and_equal_the_files(root):
    from pilepick.data.annotations import read_annotations

    ds = PileDataset(root, split="train")
    on_disk = read_annotations(root / "train" / "annotations.json").images
    assert [ds.record(k) for k in range(len(ds))] == on_disk
    assert ds.record(-1) == on_disk[-1]
    assert all(not image.instances for image in ds.annotations.images)  # held as the file's RLE
    with pytest.raises(IndexError, match="out of range"):
        ds.record(2)


def test_paths_resolve_from_file_folder_or_split(root):
    assert resolve_annotations(root / "train" / "annotations.json") == root / "train" / "annotations.json"
    assert resolve_annotations(root / "test") == root / "test" / "annotations.json"
    assert resolve_annotations(root, "test") == root / "test" / "annotations.json"
    with pytest.raises(InvalidArgumentError, match=r"\['test', 'train'\]"):
        PileDataset(root)
    with pytest.raises(AssetFileError, match="val"):
        PileDataset(root, split="val")
    with pytest.raises(AssetFileError, match="nowhere"):
        PileDataset(root / "nowhere")


def test_missing_or_corrupt_files_are_named(root):
    (root / "train" / "images" / "1.png").unlink()
    ds = PileDataset(root, split="train")
    ds[0]
    with pytest.raises(AssetFileError, match="1.png"):
        ds[1]
    (root / "train" / "images" / "1.png").write_bytes(b"garbage")
    with pytest.raises(CorruptFileError, match="1.png"):
        ds[1]
    write_rgb(root / "train" / "images" / "1.png", np.zeros((H + 1, W, 3), np.uint8))
    with pytest.raises(CorruptFileError, match="1.png"):
        ds[1]
    (root / "test" / "annotations.json").write_text('{"images": [')
    with pytest.raises(CorruptFileError, match="annotations.json"):
        PileDataset(root, split="test")
    with pytest.raises(IndexError, match="out of range"):
        ds[5]


def test_collate_for_detection(root):
    loader = DataLoader(PileDataset(root, split="train"), batch_size=2, collate_fn=collate_fn)
    images, targets = next(iter(loader))
    assert isinstance(images, tuple) and len(images) == 2 and images[0].shape == (3, H, W)
    assert [t["image_id"] for t in targets] == [1, 2]


def test_horizontal_flip_keeps_boxes_and_masks_together(root):
    ds = PileDataset(root, split="train")
    image, target = ds[0]
    flipped, ft = RandomHorizontalFlip(p=1.0)(image, target)
    assert torch.equal(flipped, image.flip(-1))
    for k in range(2):
        cols = torch.nonzero((ft["visible_masks"][k] | ft["occluded_masks"][k]).any(0)).flatten()
        assert ft["boxes"][k, 0] == cols[0] and ft["boxes"][k, 2] == cols[-1] + 1
    assert torch.equal(target["boxes"], ds[0][1]["boxes"])  # the input target is not modified
    same, st = RandomHorizontalFlip(p=0.0)(image, target)
    assert same is image and st is target
    flips = RandomHorizontalFlip(0.5, seed=3)
    again = RandomHorizontalFlip(0.5, seed=3)
    seq = [flips(image, target)[0] is not image for _ in range(16)]
    assert seq == [again(image, target)[0] is not image for _ in range(16)]
    assert 0 < sum(seq) < 16


def tiny_synthesizer() -> Synthesizer:
    rgb = np.zeros((12, 12, 3), np.uint8)
    mask = np.zeros((12, 12), bool)
    mask[2:10, 3:9] = True
    rgb[mask] = (220, 180, 30)
    items = ItemSet([ItemObject("box", 1, [ItemView(rgb, mask)]), ItemObject("box2", 2, [ItemView(rgb, mask)])])
    region = np.zeros((48, 64), bool)
    region[8:40, 8:56] = True
    background = BinView(np.full((48, 64, 3), 60, np.uint8), region, px_per_m=300.0)
    return Synthesizer(items, SynthConfig(width=64, height=48, max_objects=5, fallback_area=100.0), background)


def test_synthetic_stream_is_deterministic_and_worker_aware(monkeypatch):
    stream = SyntheticPileDataset(tiny_synthesizer(), seed=4, length=6)
    samples = list(stream)
    assert len(samples) == 6
    image, target = samples[2]
    assert image.shape == (3, 48, 64) and target["image_id"] == 3
    assert target["boxes"].shape == (len(target["labels"]), 4) and len(target["labels"]) >= 1
    again = stream.sample(2)
    assert torch.equal(again[0], image) and torch.equal(again[1]["visible_masks"], target["visible_masks"])

    class Worker:
        id, num_workers = 1, 2

    monkeypatch.setattr(dataset_mod, "get_worker_info", lambda: Worker)
    assert [t["image_id"] for _, t in stream] == [2, 4, 6]


def test_synthetic_stream_through_a_dataloader():
    stream = SyntheticPileDataset(tiny_synthesizer(), seed=0, transforms=RandomHorizontalFlip(0.5))
    loader = DataLoader(stream, batch_size=3, collate_fn=collate_fn)
    images, targets = next(iter(loader))  # endless: take one batch
    assert len(images) == 3 and [t["image_id"] for t in targets] == [1, 2, 3]


def test_color_jitter_keeps_hue_and_depth_and_is_seeded():
    from pilepick.data.dataset import jitter_color

    gen = torch.Generator().manual_seed(0)
    rgb = torch.rand(3, H, W, generator=gen)
    depth = torch.rand(1, H, W, generator=gen) + 0.5
    assert jitter_color(rgb, 0.0, np.random.default_rng(0)) is rgb
    a = jitter_color(torch.cat([rgb, depth]), 0.4, np.random.default_rng([1, 2]))
    b = jitter_color(torch.cat([rgb, depth]), 0.4, np.random.default_rng([1, 2]))
    c = jitter_color(torch.cat([rgb, depth]), 0.4, np.random.default_rng([1, 3]))
    assert torch.equal(a, b) and not torch.equal(a, c)
    assert a.shape == (4, H, W) and torch.equal(a[3], depth[0])
    assert float(a[:3].min()) >= 0.0 and float(a[:3].max()) <= 1.0 and not torch.equal(a[:3], rgb)
    # the hue of a saturated pixel stays (its brightest channel stays the brightest)
    pure = torch.zeros(3, H, W)
    pure[0] = 0.7
    pure[1] = 0.2
    out = jitter_color(pure, 0.5, np.random.default_rng(4))
    assert bool((out[0] > out[1]).all()) and bool((out[1] >= out[2]).all())
    for bad in (-0.1, 1.5, float("nan"), True):
        with pytest.raises(InvalidArgumentError, match="color jitter strength"):
            jitter_color(rgb, bad, np.random.default_rng(0))
    with pytest.raises(InvalidArgumentError, match=r"\(3 or 4, H, W\) float"):
        jitter_color(rgb[0], 0.2, np.random.default_rng(0))
