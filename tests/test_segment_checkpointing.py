"""Fast tests of the trainer's checkpointing: validation and best.pt, saving and loading a checkpoint.

They call the trainer's private steps directly on a tiny untrained model (no training), so that
they take seconds: ``benchmarks/mutation.py checkpointing`` runs them once per planted bug.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import torch
from segment_helpers import tiny_config, write_splits

from pilepick.data.dataset import PileDataset
from pilepick.core.errors import CorruptFileError, InvalidArgumentError
from pilepick.segment.model import build_model
from pilepick.segment.sources import DatasetSource
from pilepick.segment.trainer import BEST_FILE, CHECKPOINT_FILE, CONFIG_FILE, HISTORY_FILE, TrainConfig, _load_checkpoint, _run_record, _save_checkpoint, _validate, _with_config_defaults
from pilepick.segment.step import make_sgd
from pilepick.segment.weights import load_weights, weights_classes

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_splits(tmp_path_factory.mktemp("ellipses"), seed=8, train=2, val=3)


def _setup(data: Path, out: Path, **config: object):
    """A tiny model, its optimizer, a run record and the val set; the record written as train.json."""
    train_config = TrainConfig(**{"iters": 10, "batch_size": 1, "seed": 0, **config})  # type: ignore[arg-type]
    model = build_model(tiny_config(), seed=0)
    val = PileDataset(data, split="val")
    record = _run_record(train_config, tiny_config(), DatasetSource(PileDataset(data, split="train"), 0), val, None)
    out.mkdir(parents=True, exist_ok=True)
    (out / CONFIG_FILE).write_text(json.dumps(record))
    return model, make_sgd(model), record, val, train_config


def test_validate_appends_the_scores_and_writes_best_when_first(data: Path, tmp_path: Path) -> None:
    model, _, record, val, config = _setup(data, tmp_path, val_images=2)
    history: list[dict] = [{"iter": 3, "loss": 1.0}]
    best = _validate(tmp_path, model, config, val, 4, history, None, record)
    assert len(history) == 2 and history[-1]["iter"] == 4
    summary = history[-1]["val"]
    assert summary["num_images"] == 2  # val_images limits the images scored
    assert summary["score_threshold"] in config.score_thresholds
    assert best == {"iter": 4, "val": summary}
    metadata = load_weights(tmp_path / BEST_FILE)[2]
    assert metadata["iteration"] == 4 and metadata["val"] == summary
    assert metadata["score_threshold"] == summary["score_threshold"]
    assert metadata["train_config"] == record["train_config"] and metadata["data"] == record["data"]
    assert "classes" not in summary  # the per-class table stays out of the history
    assert weights_classes(metadata) == {int(k): v for k, v in record["classes"].items()}


def test_validate_chooses_the_threshold_from_the_run_s_grid(data: Path, tmp_path: Path) -> None:
    model, _, record, val, config = _setup(data, tmp_path, val_images=1, score_thresholds=(0.07,))
    history: list[dict] = []
    _validate(tmp_path, model, config, val, 1, history, None, record)
    assert history[0]["val"]["score_threshold"] == 0.07  # not on the default grid 0.1 ... 0.9


def test_validate_scores_every_image_without_a_limit(data: Path, tmp_path: Path) -> None:
    model, _, record, val, config = _setup(data, tmp_path)
    history: list[dict] = []
    _validate(tmp_path, model, config, val, 1, history, None, record)
    assert history[0]["val"]["num_images"] == 3
    model, _, record, val, config = _setup(data, tmp_path / "more", val_images=50)
    _validate(tmp_path / "more", model, config, val, 1, history, None, record)
    assert history[1]["val"]["num_images"] == 3


def test_best_is_replaced_only_by_a_strictly_higher_mpq(data: Path, tmp_path: Path) -> None:
    model, _, record, val, config = _setup(data, tmp_path, val_images=2)
    history: list[dict] = []
    first = _validate(tmp_path, model, config, val, 2, history, None, record)
    mpq = first["val"]["mpq"]
    (tmp_path / BEST_FILE).unlink()
    tie = {"iter": 1, "val": {**first["val"], "mpq": mpq}}
    assert _validate(tmp_path, model, config, val, 3, history, tie, record) is tie  # a tie is not better
    higher = {"iter": 1, "val": {**first["val"], "mpq": mpq + 0.5}}
    assert _validate(tmp_path, model, config, val, 4, history, higher, record) is higher
    assert not (tmp_path / BEST_FILE).exists()
    lower = {"iter": 1, "val": {**first["val"], "mpq": mpq - 0.5}}
    new = _validate(tmp_path, model, config, val, 5, history, lower, record)
    assert new["iter"] == 5 and new["val"]["mpq"] == mpq
    assert load_weights(tmp_path / BEST_FILE)[2]["iteration"] == 5
    assert [h["iter"] for h in history] == [2, 3, 4, 5]


def test_checkpoint_round_trip_restores_model_optimizer_and_history(data: Path, tmp_path: Path) -> None:
    model, optimizer, record, _, _ = _setup(data, tmp_path)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.25)
    for group in optimizer.param_groups:
        group["lr"] = 0.0125
    history = [{"iter": 5, "loss": 2.5}, {"iter": 6, "val": {"mpq": 0.125}}]
    best = {"iter": 6, "val": {"mpq": 0.125}}
    _save_checkpoint(tmp_path, model, optimizer, 6, history, best, 12.5)
    assert json.loads((tmp_path / HISTORY_FILE).read_text()) == history
    fresh = build_model(tiny_config(), seed=1)
    fresh_opt = make_sgd(fresh)
    state = _load_checkpoint(tmp_path, record, fresh, fresh_opt)
    assert state == {"iteration": 6, "history": history, "best": best, "seconds": 12.5}
    saved, loaded = model.state_dict(), fresh.state_dict()
    assert saved.keys() == loaded.keys() and all(torch.equal(saved[k], loaded[k]) for k in saved)
    assert fresh_opt.param_groups[0]["lr"] == 0.0125


def test_checkpoint_without_a_best_loads_none(data: Path, tmp_path: Path) -> None:
    model, optimizer, record, _, _ = _setup(data, tmp_path)
    _save_checkpoint(tmp_path, model, optimizer, 0, [], None)
    state = _load_checkpoint(tmp_path, record, model, optimizer)
    assert state == {"iteration": 0, "history": [], "best": None, "seconds": 0.0}


def test_load_refuses_a_run_with_other_settings_and_names_them(data: Path, tmp_path: Path) -> None:
    model, optimizer, record, _, _ = _setup(data, tmp_path)
    _save_checkpoint(tmp_path, model, optimizer, 2, [], None)
    other = {**record, "train_config": {**record["train_config"], "seed": 9}}
    message = (f"cannot resume {str(tmp_path)!r}: its run differs in ['train_config']; use the same settings, "
               "or a new --out folder")
    with pytest.raises(InvalidArgumentError, match=re.escape(message)):
        _load_checkpoint(tmp_path, other, model, optimizer)


def test_load_fills_config_fields_a_run_recorded_before_them(data: Path, tmp_path: Path) -> None:
    model, optimizer, record, _, _ = _setup(data, tmp_path)
    old = json.loads(json.dumps(record))
    del old["model_config"]["mask_class_weights"], old["model_config"]["input"]
    (tmp_path / CONFIG_FILE).write_text(json.dumps(old))
    _save_checkpoint(tmp_path, model, optimizer, 3, [], None)
    assert _load_checkpoint(tmp_path, record, model, optimizer)["iteration"] == 3


def test_with_config_defaults_fills_or_leaves_invalid_as_is() -> None:
    full = tiny_config().to_dict()
    partial = {k: v for k, v in full.items() if k != "depth_std"}
    assert _with_config_defaults(partial) == full
    assert _with_config_defaults({"bogus": 1}) == {"bogus": 1}
    assert _with_config_defaults(None) is None


@pytest.mark.parametrize("damage", ["run file", "checkpoint bytes", "format", "iteration high", "iteration low"])
def test_load_names_a_damaged_file(data: Path, tmp_path: Path, damage: str) -> None:
    model, optimizer, record, _, _ = _setup(data, tmp_path)
    _save_checkpoint(tmp_path, model, optimizer, 4, [], None)
    path = tmp_path / CHECKPOINT_FILE
    if damage == "run file":
        (tmp_path / CONFIG_FILE).write_text("{not json")
        path = tmp_path / CONFIG_FILE
    elif damage == "checkpoint bytes":
        path.write_bytes(b"\x00" * 64)
    else:
        payload = torch.load(path, weights_only=True)
        if damage == "format":
            payload["format"] = "something else"
        else:
            payload["iteration"] = 11 if damage == "iteration high" else -1
        torch.save(payload, path)
    expected = {"format": "format 'something else', expected 'pilepick-train-checkpoint'",
                "iteration high": "at iteration 11, beyond the run", "iteration low": "at iteration -1"}
    with pytest.raises(CorruptFileError, match=path.name) as caught:
        _load_checkpoint(tmp_path, record, model, optimizer)
    assert expected.get(damage, "") in str(caught.value)


def test_a_checkpoint_at_the_last_iteration_loads(data: Path, tmp_path: Path) -> None:
    model, optimizer, record, _, _ = _setup(data, tmp_path)
    _save_checkpoint(tmp_path, model, optimizer, 10, [], None)  # iters = 10: a finished run
    assert _load_checkpoint(tmp_path, record, model, optimizer)["iteration"] == 10
