"""Tests for pilepick.data.sim_dataset."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pycocotools.coco import COCO

from pilepick.assets import Catalog
from pilepick.core.io import read_depth, read_rgb
from pilepick.data.annotations import read_annotations
from pilepick.data.sim_dataset import (SPLITS, TEST_SEED_BASE, RenderPool, SimDatasetConfig, build_sim_dataset,
                                       split_seeds, split_sizes)
from pilepick.core.errors import InvalidArgumentError
from pilepick.sim.ground_truth import render_ground_truth
from pilepick.sim.layout import WorkspaceLayout
from pilepick.sim.render import SceneRenderer

pytestmark = pytest.mark.filterwarnings("ignore:__array__ implementation:DeprecationWarning")

CONFIG = SimDatasetConfig(num_scenes=3, frames_per_scene=3, num_objects=4, width=160, height=120, seed=2)


@pytest.fixture(scope="module")
def dataset(catalog: Catalog, tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("sim")
    summary = build_sim_dataset(out, CONFIG, catalog=catalog, progress=False)
    return out, summary


def test_layout_and_splits(dataset):
    out, summary = dataset
    meta = json.loads((out / "dataset.json").read_text())
    seeds = {}
    for split in SPLITS:
        ann = read_annotations(out / split / "annotations.json")
        seeds[split] = set(ann.info["pile_seeds"])
        assert ann.info["split"] == split and seeds[split] == set(meta["splits"][split]["pile_seeds"])
        assert {im.extra["pile_seed"] for im in ann.images} == seeds[split]
        assert len(ann.images) == summary.splits[split].num_images
        for im in ann.images:
            assert (im.width, im.height) == (160, 120)
            assert read_rgb(ann.image_path(im)).shape == (120, 160, 3)
            depth = read_depth(ann.depth_path(im))
            assert 0.5 < float(np.median(depth)) < 1.2  # the top camera is 1 m above the floor
    assert all(len(s) == 1 for s in seeds.values())  # 3 piles: one per split
    assert not (seeds["train"] | seeds["val"]) & seeds["test"] and not seeds["train"] & seeds["val"]
    assert all(TEST_SEED_BASE <= s < 2 * TEST_SEED_BASE for s in seeds["test"])
    assert all(s < TEST_SEED_BASE for s in seeds["train"] | seeds["val"])
    assert meta["test_seed_range"] == [TEST_SEED_BASE, 2 * TEST_SEED_BASE]


def test_seed_draws_are_disjoint_unique_and_reproducible():
    config = SimDatasetConfig(num_scenes=200, seed=11)
    seeds = split_seeds(config)
    assert split_sizes(200, 0.1, 0.1) == {"train": 160, "val": 20, "test": 20}
    assert {k: len(v) for k, v in seeds.items()} == {"train": 160, "val": 20, "test": 20}
    everything = [s for v in seeds.values() for s in v]
    assert len(set(everything)) == 200
    assert min(seeds["test"]) >= TEST_SEED_BASE > max(seeds["train"] + seeds["val"])
    assert split_seeds(config) == seeds
    # test piles of one dataset are never training piles of another
    other = split_seeds(SimDatasetConfig(num_scenes=200, seed=12))
    assert not set(other["train"]) & set(seeds["test"])
    assert split_sizes(2, 0.1, 0.1) == {"train": 2, "val": 0, "test": 0}


def test_frames_remove_an_unoccluded_object_from_the_top(dataset):
    out, _ = dataset
    ann = read_annotations(out / "train" / "annotations.json")
    frames = sorted(ann.images, key=lambda im: im.extra["frame"])
    assert [im.extra["frame"] for im in frames] == [0, 1, 2]
    for before, after in zip(frames, frames[1:]):
        (gone,) = set(after.extra["removed"]) - set(before.extra["removed"])
        shown = {inst.extra["instance"]: inst for inst in before.instances}
        assert gone not in {inst.extra["instance"] for inst in after.instances}
        if gone in shown:  # nobody occluded the object that was taken out
            assert shown[gone].occluded_by == []
        assert len(after.instances) <= len(before.instances)


def test_the_object_taken_out_is_the_highest_unoccluded_one(dataset):
    """Between frames, the object removed is, of the objects in view that nobody occludes, the one
    whose body frame stands highest (world z of its pose). Judged on every split's frames."""
    out, _ = dataset
    choices = 0  # removals where another unoccluded object, lower down, could have been taken
    for split in SPLITS:
        frames = sorted(read_annotations(out / split / "annotations.json").images, key=lambda im: im.extra["frame"])
        for before, after in zip(frames, frames[1:]):
            (gone,) = set(after.extra["removed"]) - set(before.extra["removed"])
            free = {inst.extra["instance"]: inst.extra["pose"][2] for inst in before.instances if not inst.occluded_by}
            assert gone in free, f"{split} frame {before.extra['frame']}: removed {gone}, free {sorted(free)}"
            assert free[gone] == max(free.values())
            choices += any(z < free[gone] for z in free.values())
    assert choices >= 1, "no frame had a choice between free objects: the test would not see 'lowest'"


def test_annotation_invariants_and_pycocotools(dataset):
    out, _ = dataset
    for split in SPLITS:
        path = out / split / "annotations.json"
        ann = read_annotations(path)
        ids = [inst.id for im in ann.images for inst in im.instances]
        assert len(ids) == len(set(ids))
        coco = COCO(str(path))
        for im in ann.images:
            visible = np.stack([inst.visible for inst in im.instances])
            assert (visible.sum(0) <= 1).all()
            for inst in im.instances:
                assert not (inst.visible & ~inst.amodal).any()
                np.testing.assert_array_equal(coco.annToMask(coco.anns[inst.id]).astype(bool), inst.amodal)


def test_same_config_gives_the_same_bytes(catalog: Catalog, tmp_path):
    config = SimDatasetConfig(num_scenes=1, num_objects=3, width=96, height=72, seed=5, write_depth=False)
    for name in ("a", "b"):
        build_sim_dataset(tmp_path / name, config, catalog=catalog, progress=False)
    for rel in ("dataset.json", "train/annotations.json", "train/images/000000.png"):
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes(), rel
    with pytest.raises(InvalidArgumentError, match="already holds"):
        build_sim_dataset(tmp_path / "a", config, catalog=catalog, progress=False)
    build_sim_dataset(tmp_path / "a", config, catalog=catalog, overwrite=True, progress=False)


def test_the_render_pool_renders_what_the_pile_scene_renders(catalog: Catalog, pile12):
    scene = pile12.scene
    with SceneRenderer(scene, 160, 120) as own:
        direct = render_ground_truth(own)
    with RenderPool(catalog, WorkspaceLayout(), 160, 120) as pool:
        pooled = pool.render(scene, list(range(len(scene.instances))))
    np.testing.assert_array_equal(direct.rgb, pooled.rgb)
    for a, b in zip(direct.instances, pooled.instances):
        assert (a.index, a.class_id) == (b.index, b.class_id)
        np.testing.assert_array_equal(a.visible, b.visible)
        np.testing.assert_array_equal(a.amodal, b.amodal)


def test_bad_configs_are_rejected(catalog: Catalog, tmp_path):
    with pytest.raises(InvalidArgumentError, match="num_scenes"):
        SimDatasetConfig(num_scenes=0)
    with pytest.raises(InvalidArgumentError, match="fraction"):
        SimDatasetConfig(val_fraction=0.6, test_fraction=0.5)
    with pytest.raises(InvalidArgumentError, match="num_objects 41"):
        build_sim_dataset(tmp_path, SimDatasetConfig(num_objects=41), catalog=catalog, progress=False)


def test_images_beyond_the_offscreen_buffer_or_the_image_cap_are_refused_at_once():
    with pytest.raises(InvalidArgumentError, match="image size 5000x4000 must be at most 640x480"):
        SimDatasetConfig(width=5000, height=4000)
    SimDatasetConfig(width=640, height=480)  # the env's largest
    with pytest.raises(InvalidArgumentError, match=r"num_scenes 1000000000000 x frames_per_scene 1 = "
                                                   r"1000000000000 images must be at most 100,000: "):
        SimDatasetConfig(num_scenes=10**12)  # before any seed is drawn (numpy could not: ValueError)
    with pytest.raises(InvalidArgumentError, match="50000 x frames_per_scene 3 = 150000 images"):
        SimDatasetConfig(num_scenes=50_000, frames_per_scene=3)


def test_a_build_refused_by_its_backend_leaves_the_folder_untouched(catalog: Catalog, tmp_path):
    out = tmp_path / "data"
    with pytest.raises(InvalidArgumentError, match="only used by the ray backend"):
        build_sim_dataset(out, CONFIG, catalog=catalog, workers=2, progress=False)
    assert not out.exists()
    pytest.importorskip("ray")
    from pilepick.core.errors import ClusterUnreachableError

    with pytest.raises(ClusterUnreachableError):  # nothing listens on port 1
        build_sim_dataset(out, CONFIG, catalog=catalog, backend="ray", address="127.0.0.1:1", progress=False)
    assert not out.exists()
    summary = build_sim_dataset(out, CONFIG, catalog=catalog, progress=False)  # not "already holds a dataset"
    assert summary.num_scenes == 3
