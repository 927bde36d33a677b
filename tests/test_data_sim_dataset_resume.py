"""A sim dataset is complete only at the end; a killed build is refused by loaders and resumable,
with the same bytes as an uninterrupted build; depth files are checked against their records."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pilepick.assets import Catalog
from pilepick.core.io import write_depth
from pilepick.data import sim_dataset
from pilepick.data.dataset import PileDataset
from pilepick.data.sim_dataset import BUILD_FILE, DATASET_FILE, SimDatasetConfig, build_sim_dataset
from pilepick.core.errors import CorruptFileError, InvalidArgumentError

CONFIG = SimDatasetConfig(num_scenes=3, num_objects=3, width=96, height=72, seed=4)


class Killed(Exception):
    """Stands for the build's process being killed."""


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _killed_build(out: Path, catalog: Catalog, monkeypatch: pytest.MonkeyPatch, at_split: str | None) -> None:
    """A build killed while writing ``at_split``'s annotations (None: just before dataset.json)."""
    real = sim_dataset.write_annotations

    def write_annotations(path, annotations):
        if path.parent.name == at_split:
            raise Killed
        real(path, annotations)

    def write_dataset_file(*args):
        raise Killed

    with monkeypatch.context() as m:
        m.setattr(sim_dataset, "write_annotations", write_annotations)
        if at_split is None:
            m.setattr(sim_dataset, "_write_dataset_file", write_dataset_file)
        with pytest.raises(Killed):
            build_sim_dataset(out, CONFIG, catalog=catalog, progress=False)


@pytest.mark.parametrize("at_split", [None, "val"])
def test_killed_build_is_refused_then_resumed_to_the_same_bytes(catalog: Catalog, tmp_path: Path, monkeypatch,
                                                                at_split):
    build_sim_dataset(tmp_path / "whole", CONFIG, catalog=catalog, progress=False)
    out = tmp_path / "killed"
    _killed_build(out, catalog, monkeypatch, at_split)
    assert (out / "train" / "annotations.json").is_file() and not (out / DATASET_FILE).exists()
    with pytest.raises(CorruptFileError, match="--resume"):
        PileDataset(out, split="train")
    with pytest.raises(InvalidArgumentError, match="already holds"):
        build_sim_dataset(out, CONFIG, catalog=catalog, progress=False)
    summary = build_sim_dataset(out, CONFIG, catalog=catalog, resume=True, progress=False)
    assert summary.num_scenes == 3 and not (out / BUILD_FILE).exists()
    assert _files(out) == _files(tmp_path / "whole")
    assert len(PileDataset(out, split="train")) == summary.splits["train"].num_images


def test_resume_needs_a_killed_build_with_the_same_config(catalog: Catalog, tmp_path: Path, monkeypatch):
    with pytest.raises(InvalidArgumentError, match="no killed build"):
        build_sim_dataset(tmp_path / "empty", CONFIG, catalog=catalog, resume=True, progress=False)
    _killed_build(tmp_path / "k", catalog, monkeypatch, "val")
    other = SimDatasetConfig(**{**CONFIG.__dict__, "seed": 5})
    with pytest.raises(InvalidArgumentError, match="another config"):
        build_sim_dataset(tmp_path / "k", other, catalog=catalog, resume=True, progress=False)
    with pytest.raises(InvalidArgumentError, match="exclude"):
        build_sim_dataset(tmp_path / "k", CONFIG, catalog=catalog, resume=True, overwrite=True, progress=False)


def test_an_overwrite_that_is_killed_leaves_no_complete_marker(catalog: Catalog, tmp_path: Path, monkeypatch):
    build_sim_dataset(tmp_path, CONFIG, catalog=catalog, progress=False)
    real = sim_dataset.write_annotations

    def killed(path, annotations):
        raise Killed

    monkeypatch.setattr(sim_dataset, "write_annotations", killed)
    with pytest.raises(Killed):
        build_sim_dataset(tmp_path, CONFIG, catalog=catalog, overwrite=True, progress=False)
    monkeypatch.setattr(sim_dataset, "write_annotations", real)
    assert not (tmp_path / DATASET_FILE).exists()


def test_depth_of_the_wrong_size_is_refused(catalog: Catalog, tmp_path: Path):
    build_sim_dataset(tmp_path, CONFIG, catalog=catalog, progress=False)
    dataset = PileDataset(tmp_path, split="train")
    depth = dataset.depth(0)
    assert depth.shape == (72, 96) and depth.dtype == np.float32
    write_depth(dataset.annotations.depth_path(dataset.record(0)), np.ones((70, 96), np.float32))
    with pytest.raises(CorruptFileError, match="96x70"):
        dataset.depth(0)
