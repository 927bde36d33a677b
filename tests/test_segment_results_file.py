"""Tests for pilepick.segment.results_file and ``pilepick eval --predictions``: any model's
predictions scored with the project's metric."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from segment_helpers import make_scene, write_dataset

from pilepick.cli import main
from pilepick.data.rle import encode_rle
from pilepick.data.dataset import PileDataset
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError
from pilepick.segment.evaluation import score_predictions
from pilepick.segment.results_file import predictions_to_results, read_predictions, write_predictions


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("results_file")
    rng = np.random.default_rng(7)
    write_dataset(root, [make_scene(rng) for _ in range(3)])
    return root


def _perfect_entries(dataset: PileDataset, score: float = 0.9) -> list[dict]:
    entries = []
    for k in range(len(dataset)):
        record = dataset.record(k)
        for inst in record.instances:
            entries.append({"image_id": int(record.id), "category_id": inst.category_id, "score": score,
                            "visible_mask": encode_rle(inst.visible), "occluded_mask": encode_rle(inst.occluded)})
    return entries


def _write(path: Path, entries: object) -> Path:
    path.write_text(json.dumps(entries))
    return path


def test_perfect_predictions_file_scores_one(data: Path, tmp_path: Path) -> None:
    dataset = PileDataset(data)
    images = read_predictions(_write(tmp_path / "p.json", _perfect_entries(dataset)), dataset)
    assert len(images) == 3 and all(len(im.pred) == len(im.gt) for im in images)
    result = score_predictions(images, 0.5).overall
    assert result.mpq == pytest.approx(1.0) and result.voc_ap50_amodal == pytest.approx(1.0)
    # written back, the same file
    ids = [int(dataset.record(k).id) for k in range(3)]
    write_predictions(tmp_path / "again.json", images, ids)
    again = read_predictions(tmp_path / "again.json", dataset)
    assert predictions_to_results(again, ids) == predictions_to_results(images, ids)


def test_eval_command_scores_a_predictions_file(data: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    dataset = PileDataset(data)
    entries = _perfect_entries(dataset)
    dropped = [e for e in entries if e["image_id"] != int(dataset.record(0).id)]  # image 0 predicted empty
    path = _write(tmp_path / "p.json", dropped)
    assert main(["eval", "--predictions", str(path), "--data", str(data), "--json", "--settings", "score_threshold=0.05",
                 "--no-progress"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["predictions"] == str(path) and report["score_threshold"] == 0.05
    fn = sum(c["fn"] for c in report["classes"])
    assert fn == len(dataset.record(0).instances) and 0.0 < report["mpq"] < 1.0
    assert "voc_ap50_amodal" in report and "ap50" in report
    assert [b["label"] for b in report["recall_by_visible"]] == ["<20%", "20-50%", "50-80%", ">=80%"]
    assert set(report["occluded_area_ratio"]) == {"median", "mean", "count", "empty_fraction"}
    assert main(["eval", "--predictions", str(path), "--data", str(data), "--variant", "authors",
                 "--background", "own-boxes", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "detection recall by true visible fraction" in text and "authors PQ" in text
    assert main(["eval", "--predictions", str(path), "--data", str(data), "--settings", "proposals=50"]) == 2
    assert "--settings proposals needs --weights" in capsys.readouterr().err
    assert main(["eval", "--predictions", str(path), "--data", str(data), "--settings",
                 "score_threshold=0.1,occluded_bias=0.5"]) == 2
    assert "--settings occluded_bias needs --weights" in capsys.readouterr().err
    assert main(["eval", "--predictions", str(path), "--data", str(data), "--settings", "find_target=1"]) == 2
    err = capsys.readouterr().err
    assert "--settings option 'find_target' in 'find_target=1' is not one of" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("change, error, words", [
    (lambda e: e.update(image_id=999), InvalidArgumentError, "image_id 999"),
    (lambda e: e.update(category_id=42), InvalidArgumentError, "category_id 42"),
    (lambda e: e.update(visible_mask=encode_rle(np.zeros((10, 10), bool))), InvalidArgumentError,
     "visible_mask"),
    (lambda e: e.pop("occluded_mask"), InvalidArgumentError, "lacks ['occluded_mask']"),
    (lambda e: e.update(score=float("nan")), InvalidArgumentError, "score nan"),
    (lambda e: e.update(score=1.5), InvalidArgumentError, "score 1.5 must be a number in [0, 1]"),
    (lambda e: e.update(score=-0.1), InvalidArgumentError, "score -0.1 must be a number in [0, 1]"),
    (lambda e: e.update(occluded_mask=e["visible_mask"]), InvalidArgumentError, "both visible and occluded"),
])
def test_bad_entries_raise_named_errors(data: Path, tmp_path: Path, change, error, words: str) -> None:
    dataset = PileDataset(data)
    entries = _perfect_entries(dataset)
    change(entries[1])
    with pytest.raises(error, match="entry 1") as info:
        read_predictions(_write(tmp_path / "bad.json", entries), dataset)
    assert words in str(info.value)


def test_bad_files(data: Path, tmp_path: Path) -> None:
    dataset = PileDataset(data)
    with pytest.raises(AssetFileError, match="missing.json"):
        read_predictions(tmp_path / "missing.json", dataset)
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(CorruptFileError, match="not JSON"):
        read_predictions(tmp_path / "x.json", dataset)
    with pytest.raises(CorruptFileError, match="expected a JSON list"):
        read_predictions(_write(tmp_path / "d.json", {"image_id": 1}), dataset)
    assert main(["eval", "--predictions", str(tmp_path / "missing.json"), "--data", str(data)]) == 2
