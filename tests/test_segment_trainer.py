"""Tests for the training loop, model evaluation and the train / eval commands."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from segment_helpers import tiny_config, write_splits

from pilepick.cli import main
from pilepick.data.dataset import PileDataset
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError
from pilepick.perception.learned import LearnedPerception
from pilepick.segment.config import SAMPLING_SETTINGS, TEST_SETTINGS
from pilepick.segment.evaluation import choose_score_threshold, evaluate_model, predict_dataset, score_predictions
from pilepick.segment.metrics import evaluate
from pilepick.segment.sources import DatasetSource
from pilepick.segment.trainer import TrainConfig, lr_at, train
from pilepick.segment.step import SGDConfig
from pilepick.segment.weights import load_weights

torch.set_num_threads(2)


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A dataset folder with train (4 images) and val (2 images) splits of coloured ellipses."""
    return write_splits(tmp_path_factory.mktemp("ellipses"), seed=3, train=4, val=2)


def quick(iters: int = 4, **changes: object) -> TrainConfig:
    values: dict[str, object] = dict(iters=iters, batch_size=2, seed=0, sgd=SGDConfig(lr=0.01, warmup_iters=2),
                                     val_every=2, checkpoint_every=1, log_every=1)
    values.update(changes)
    return TrainConfig(**values)  # type: ignore[arg-type]


def run(data: Path, out: Path, config: TrainConfig, **kwargs: object):
    source = DatasetSource(PileDataset(data, split="train"), config.seed)
    return train(out, tiny_config(), config, source, PileDataset(data, split="val"), progress=False,
                 **kwargs)  # type: ignore[arg-type]


def weights_of(path: Path) -> dict[str, torch.Tensor]:
    return load_weights(path)[0].state_dict()


def same_weights(a: Path, b: Path) -> bool:
    wa, wb = weights_of(a), weights_of(b)
    return wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)


def test_train_writes_the_run_files_and_the_best_checkpoint(data: Path, tmp_path: Path) -> None:
    result = run(data, tmp_path / "run", quick())
    out = tmp_path / "run"
    for name in ("train.json", "checkpoint.pt", "history.json", "best.pt", "last.pt"):
        assert (out / name).is_file(), name
    vals = [h for h in result.history if "val" in h]
    assert [v["iter"] for v in vals] == [2, 4]
    assert result.best_val == max(vals, key=lambda v: v["val"]["mpq"])["val"]
    _, config, meta = load_weights(result.best_path)
    assert config == tiny_config() and meta["iteration"] == result.best_iteration
    losses = [h["loss"] for h in result.history if "loss" in h]
    assert len(losses) == 4 and all(np.isfinite(losses))
    record = json.loads((out / "train.json").read_text())
    assert record["train_config"]["iters"] == 4 and record["data"]["images"] == 4


def test_same_seed_same_weights_and_another_seed_differs(data: Path, tmp_path: Path) -> None:
    run(data, tmp_path / "a", quick(3, val_every=0))
    run(data, tmp_path / "b", quick(3, val_every=0))
    run(data, tmp_path / "c", quick(3, val_every=0, seed=1))
    assert same_weights(tmp_path / "a" / "last.pt", tmp_path / "b" / "last.pt")
    assert not same_weights(tmp_path / "a" / "last.pt", tmp_path / "c" / "last.pt")


class _Interrupted(RuntimeError):
    pass


def test_resumed_run_ends_with_the_uninterrupted_weights(data: Path, tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    config = quick(5)
    run(data, tmp_path / "straight", config)
    real = DatasetSource.sample

    def crash_at_iteration_3(self: DatasetSource, index: int):  # type: ignore[no-untyped-def]
        if index >= 3 * config.batch_size:
            raise _Interrupted
        return real(self, index)

    monkeypatch.setattr(DatasetSource, "sample", crash_at_iteration_3)
    with pytest.raises(_Interrupted):
        run(data, tmp_path / "resumed", config)
    monkeypatch.setattr(DatasetSource, "sample", real)
    assert not (tmp_path / "resumed" / "last.pt").exists()
    result = run(data, tmp_path / "resumed", config, resume=True)
    straight = json.loads((tmp_path / "straight" / "history.json").read_text())
    assert same_weights(tmp_path / "straight" / "last.pt", tmp_path / "resumed" / "last.pt")
    assert same_weights(tmp_path / "straight" / "best.pt", tmp_path / "resumed" / "best.pt")
    assert result.history == straight
    # the training time counts the call before the resume (up to its last checkpoint) too
    assert result.train_seconds > result.wall_time > 0
    assert load_weights(result.last_path)[2]["train_seconds"] == result.train_seconds


def test_a_folder_holding_a_run_is_not_overwritten_by_accident(data: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    run(data, out, quick(1, val_every=0))
    before = (out / "last.pt").read_bytes()
    with pytest.raises(InvalidArgumentError, match="already holds a training run"):
        run(data, out, quick(1, val_every=0))
    with pytest.raises(InvalidArgumentError, match="train_config"):
        run(data, out, quick(2, val_every=0), resume=True)
    assert (out / "last.pt").read_bytes() == before
    run(data, out, quick(2, val_every=0), overwrite=True)
    with pytest.raises(InvalidArgumentError, match="tpu0"):
        run(data, out, quick(2, val_every=0), overwrite=True, device="tpu0")


def test_init_starts_from_given_weights_and_records_them(data: Path, tmp_path: Path) -> None:
    first = run(data, tmp_path / "first", quick(2, val_every=0))
    more = run(data, tmp_path / "more", quick(1, val_every=0, seed=5), init=first.last_path)
    scratch = run(data, tmp_path / "scratch", quick(1, val_every=0, seed=5))
    start = weights_of(first.last_path)
    after, scratch_w = weights_of(more.last_path), weights_of(scratch.last_path)
    # One step from the given weights stays near them; from scratch (same seed) it does not.
    near = sum(float((after[k] - start[k]).abs().sum()) for k in start)
    far = sum(float((scratch_w[k] - start[k]).abs().sum()) for k in start)
    assert 0 < near < far
    record = json.loads((tmp_path / "more" / "train.json").read_text())
    assert record["init"]["weights"] == str(first.last_path) and record["init"]["iteration"] == 2
    assert load_weights(more.last_path)[2]["init"]["sha256"] == record["init"]["sha256"]
    assert json.loads((tmp_path / "scratch" / "train.json").read_text())["init"] is None


def test_init_with_other_model_settings_or_a_missing_file_names_it(data: Path, tmp_path: Path) -> None:
    first = run(data, tmp_path / "first", quick(1, val_every=0))
    source = DatasetSource(PileDataset(data, split="train"), 0)
    other = dataclasses.replace(tiny_config(), rpn_hidden_channels=16)
    with pytest.raises(InvalidArgumentError, match="rpn_hidden_channels"):
        train(tmp_path / "other", other, quick(1, val_every=0), source, init=first.last_path, progress=False)
    with pytest.raises(AssetFileError, match="nothing.pt"):
        run(data, tmp_path / "missing", quick(1, val_every=0), init=tmp_path / "nothing.pt")
    assert not (tmp_path / "other").exists() and not (tmp_path / "missing").exists()


def test_init_at_another_input_scale_keeps_every_tensor_but_not_another_anchor_count(
        data: Path, tmp_path: Path) -> None:
    first = run(data, tmp_path / "first", quick(1, val_every=0))
    source = DatasetSource(PileDataset(data, split="train"), 0)
    base = tiny_config()
    larger = dataclasses.replace(base, min_size=2 * base.min_size, max_size=2 * base.max_size,
                                 anchor_sizes=tuple(2 * s for s in base.anchor_sizes))
    train(tmp_path / "larger", larger, quick(1, val_every=0), source, init=first.last_path, progress=False)
    record = json.loads((tmp_path / "larger" / "train.json").read_text())
    assert record["init"]["reinitialised"] == []  # the scale shapes no tensor
    assert load_weights(tmp_path / "larger" / "last.pt")[1].min_size == 2 * base.min_size
    fewer = dataclasses.replace(base, anchor_sizes=base.anchor_sizes[:-1])
    with pytest.raises(InvalidArgumentError, match="anchor_sizes"):
        train(tmp_path / "fewer", fewer, quick(1, val_every=0), source, init=first.last_path, progress=False)


def test_init_with_other_training_samples_or_test_settings_keeps_every_tensor(data: Path, tmp_path: Path) -> None:
    first = run(data, tmp_path / "first", quick(1, val_every=0))
    base = tiny_config()
    for name, value in (("rois_per_image", 2 * base.rois_per_image), ("roi_positive_fraction", 0.5),
                        ("rpn_post_nms_train", 2 * base.rpn_post_nms_train), ("occluded_logit_bias", 0.5)):
        assert getattr(base, name) != value and name in (*SAMPLING_SETTINGS, *TEST_SETTINGS)
        out = tmp_path / name
        train(out, dataclasses.replace(base, **{name: value}), quick(1, val_every=0),
              DatasetSource(PileDataset(data, split="train"), 0), init=first.last_path, progress=False)
        assert json.loads((out / "train.json").read_text())["init"]["reinitialised"] == []
        assert getattr(load_weights(out / "last.pt")[1], name) == value


def test_train_command_sets_the_rois_and_their_positive_share(data: Path, tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    args = ["train", "--data", str(data), "--iters", "1", "--val-every", "1", "--base-width", "8",
            "--threads", "1", "--no-progress"]
    assert main([*args, "--out", str(tmp_path / "first"), "--rois-per-image", "16"]) == 0
    more = [*args, "--init", str(tmp_path / "first" / "last.pt"), "--rois-per-image", "32",
            "--roi-positive-fraction", "0.5", "--min-visible-pixels", "1", "--out", str(tmp_path / "more")]
    assert main(more) == 0
    record = json.loads((tmp_path / "more" / "train.json").read_text())
    config = record["model_config"]
    assert (config["rois_per_image"], config["roi_positive_fraction"]) == (32, 0.5)
    assert record["train_config"]["min_visible_pixels"] == 1
    capsys.readouterr()
    assert main([*args, "--out", str(tmp_path / "bad"), "--roi-positive-fraction", "1.5"]) != 0
    assert "roi_positive_fraction" in capsys.readouterr().err


def test_corrupt_checkpoint_names_the_file(data: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    run(data, out, quick(1, val_every=0))
    (out / "checkpoint.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CorruptFileError, match="checkpoint.pt"):
        run(data, out, quick(1, val_every=0), resume=True)


def test_schedule_warms_up_then_drops_at_two_thirds_and_eight_ninths() -> None:
    config = TrainConfig(iters=90, sgd=SGDConfig(lr=0.02, warmup_iters=10))
    assert lr_at(0, config) == pytest.approx(0.002)
    assert lr_at(9, config) == lr_at(59, config) == pytest.approx(0.02)
    assert lr_at(60, config) == pytest.approx(0.002)
    assert lr_at(80, config) == pytest.approx(0.0002)
    with pytest.raises(InvalidArgumentError, match="iters"):
        TrainConfig(iters=0)
    with pytest.raises(InvalidArgumentError, match="lr_steps"):
        TrainConfig(lr_steps=(1.5,))


def test_evaluation_scores_pq_above_the_threshold_and_ap_on_every_detection(data: Path, tmp_path: Path) -> None:
    result = run(data, tmp_path / "run", quick(2, val_every=0))
    model = load_weights(result.last_path)[0]
    val = PileDataset(data, split="val")
    images = predict_dataset(model, val)
    assert [len(i.gt) for i in images] == [len(val.record(k).instances) for k in range(len(val))]
    kept = [(i.gt, [p for p in i.pred if p.score >= 0.3]) for i in images]
    got = evaluate_model(model, val, score_threshold=0.3).overall
    assert got.mpq == evaluate(kept, compute_ap=False).overall.mpq
    assert got.map == evaluate([(i.gt, i.pred) for i in images]).overall.map
    threshold, mpq = choose_score_threshold(images, (0.2, 0.4))
    assert threshold in (0.2, 0.4) and mpq == score_predictions(images, threshold).overall.mpq
    other = 0.4 if threshold == 0.2 else 0.2
    assert mpq >= score_predictions(images, other).overall.mpq
    with pytest.raises(InvalidArgumentError, match="score_threshold"):
        evaluate_model(model, val, score_threshold=1.5)


def test_validation_stores_its_threshold_with_the_weights(data: Path, tmp_path: Path) -> None:
    result = run(data, tmp_path / "run", quick(2, val_every=1, score_thresholds=(0.3, 0.6)))
    _, _, meta = load_weights(result.best_path)
    assert meta["score_threshold"] in (0.3, 0.6) and meta["score_threshold"] == meta["val"]["score_threshold"]
    assert LearnedPerception(result.best_path).score_threshold == meta["score_threshold"]
    assert LearnedPerception(result.best_path, score_threshold=0.9).score_threshold == 0.9


def test_train_and_eval_commands(data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cli"
    args = ["train", "--model", "softmax", "--data", str(data), "--out", str(out), "--iters", "2",
            "--val-every", "1", "--base-width", "8", "--rois-per-image", "16", "--no-progress"]
    assert main(args) == 0
    assert "best:" in capsys.readouterr().out
    assert main(args) == 2  # the folder holds a run now
    assert "--resume" in capsys.readouterr().err
    assert main(["eval", "--weights", str(out / "best.pt"), "--data", str(data), "--split", "val", "--json",
                 "--no-progress", "--out", str(tmp_path / "scores.json")]) == 0
    scores = json.loads(capsys.readouterr().out)
    assert scores == json.loads((tmp_path / "scores.json").read_text())
    more = [a if a != str(out) else str(tmp_path / "more") for a in args] + ["--init", str(out / "best.pt")]
    assert main(more) == 0
    assert json.loads((tmp_path / "more" / "train.json").read_text())["init"]["weights"] == str(out / "best.pt")
    assert scores["model"] == "softmax" and scores["num_images"] == 2
    for key in ("mpq", "msq", "mdq", "map", "msq_visible", "msq_occluded"):
        assert 0.0 <= scores[key] <= 1.0
    assert all("name" in c for c in scores["classes"])
    assert scores["precision"] == "fp32" and scores["proposals"] == 100  # the CPU preset's
    capsys.readouterr()  # the second training run's summary
    assert main(["eval", "--weights", str(out / "best.pt"), "--data", str(data), "--split", "val", "--json",
                 "--no-progress", "--settings", "proposals=7"]) == 0
    assert json.loads(capsys.readouterr().out)["proposals"] == 7
    assert main(["eval", "--weights", str(out / "best.pt"), "--data", str(data), "--split", "val", "--json",
                 "--no-progress", "--settings", "precision=bf16"]) == 0
    low = json.loads(capsys.readouterr().out)
    assert low["precision"] == "bf16" and low["num_images"] == 2 and 0.0 <= low["mpq"] <= 1.0
    assert main(["eval", "--weights", str(tmp_path / "missing.pt"), "--data", str(data)]) == 2
    assert "pilepick train" in capsys.readouterr().err


def test_init_for_other_classes_resizes_only_the_class_specific_layers(data: Path, tmp_path: Path) -> None:
    from pilepick.segment.init_weights import load_matching_state

    first = run(data, tmp_path / "first", quick(1, val_every=0))
    source = DatasetSource(PileDataset(data, split="train"), 0)
    wider = dataclasses.replace(tiny_config(), num_classes=5)
    train(tmp_path / "wider", wider, quick(1, val_every=0), source, init=first.last_path, progress=False)
    record = json.loads((tmp_path / "wider" / "train.json").read_text())["init"]
    resized = record["reinitialised"]
    assert record["num_classes"] == 3 and resized
    assert all(k.startswith("roi_heads.") for k in resized)
    from pilepick.segment.model import build_model

    old = weights_of(first.last_path)
    model = build_model(wider, seed=0)
    seeded = {k: v.clone() for k, v in model.state_dict().items()}
    assert load_matching_state(model, old) == resized
    new = model.state_dict()
    assert all(new[k].shape != old[k].shape and torch.equal(new[k], seeded[k]) for k in resized)
    assert all(torch.equal(new[k], old[k]) for k in old if k not in resized)
    with pytest.raises(InvalidArgumentError, match="missing"):
        load_matching_state(build_model(wider, seed=0), {k: v for k, v in old.items() if k not in resized[:1]})


def test_best_checkpoint_keeps_the_highest_validation_mpq(data: Path, tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """With distinct validation mPQs, best.pt is the model of the best one (not the worst, first or last).

    The validation scoring is real; only its mPQ is replaced by a known sequence, and the model is
    snapshotted each time it is validated. 0.6 comes twice: a later equal score is not better, so
    the earlier model is kept.
    """
    from pilepick.segment import trainer as trainer_module

    mpqs = iter([0.2, 0.6, 0.1, 0.6, 0.3])
    snapshots: list[dict[str, torch.Tensor]] = []
    real_predict, real_score = trainer_module.predict_dataset, trainer_module.score_predictions

    def predict_and_snapshot(model, *args, **kwargs):  # type: ignore[no-untyped-def]
        snapshots.append({k: v.detach().clone() for k, v in model.state_dict().items()})
        return real_predict(model, *args, **kwargs)

    def score_with_known_mpq(*args, **kwargs):  # type: ignore[no-untyped-def]
        result = real_score(*args, **kwargs)
        return dataclasses.replace(result, overall=dataclasses.replace(result.overall, mpq=next(mpqs)))

    monkeypatch.setattr(trainer_module, "predict_dataset", predict_and_snapshot)
    monkeypatch.setattr(trainer_module, "score_predictions", score_with_known_mpq)
    result = run(data, tmp_path / "run", quick(5, val_every=1))
    assert [h["val"]["mpq"] for h in result.history if "val" in h] == [0.2, 0.6, 0.1, 0.6, 0.3]
    assert len(snapshots) == 5  # validated after iterations 1..5
    assert result.best_iteration == 2 and result.best_val is not None and result.best_val["mpq"] == 0.6
    _, _, meta = load_weights(result.best_path)
    assert meta["iteration"] == 2 and meta["val"]["mpq"] == 0.6

    def equal(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> bool:
        return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)

    best, last = weights_of(result.best_path), weights_of(result.last_path)
    assert equal(best, snapshots[1])
    # The models of the other validations differ, so the check above tells them apart.
    assert not any(equal(best, snapshots[i]) for i in (0, 2, 3, 4))
    assert equal(last, snapshots[4])


def test_precision_is_checked_and_defaults_to_what_the_device_supports(monkeypatch: pytest.MonkeyPatch) -> None:
    from pilepick.segment import precision

    with pytest.raises(InvalidArgumentError, match="precision"):
        TrainConfig(precision="fp16")
    assert TrainConfig().precision is None  # resolved when training starts, then recorded
    monkeypatch.setattr(precision, "bf16_supported", lambda device="cpu": False)
    assert precision.default_precision("cpu") == "fp32"
    monkeypatch.setattr(precision, "bf16_supported", lambda device="cpu": True)
    assert precision.default_precision("cpu") == "bf16"


# --- several datasets ------------------------------------------------------------------------


def test_a_source_of_several_datasets_visits_every_image_once_an_epoch(data: Path, tmp_path: Path) -> None:
    other = write_splits(tmp_path / "other", seed=5, train=3, val=1)
    parts = [PileDataset(data, split="train"), PileDataset(other, split="train")]
    source = DatasetSource(parts, seed=0)
    assert len(source) == 7 and source.categories == parts[0].categories
    every = sorted(part[k][0].numpy().tobytes() for part in parts for k in range(len(part)))
    for epoch in (0, 1):
        seen = sorted(source.sample(7 * epoch + k)[0].numpy().tobytes() for k in range(7))
        assert seen == every
    assert [source.sample(k)[0].sum() for k in range(7)] != [source.sample(7 + k)[0].sum() for k in range(7)]
    again = DatasetSource(parts, seed=0)
    assert all(torch.equal(again.sample(k)[0], source.sample(k)[0]) for k in range(7))
    size = [parts[0].annotations.images[0].width, parts[0].annotations.images[0].height]
    assert source.describe() == {"kind": "dataset", "annotations": [str(p.path) for p in parts], "images": 7,
                                 "image_size": size}
    assert DatasetSource(parts[0], seed=0).describe()["annotations"] == str(parts[0].path)


def test_datasets_of_other_classes_are_refused_by_name(data: Path, tmp_path: Path) -> None:
    renamed = tmp_path / "renamed"
    shutil.copytree(data / "train", renamed)
    annotations = json.loads((renamed / "annotations.json").read_text())
    annotations["categories"][0]["name"] = "something_else"
    (renamed / "annotations.json").write_text(json.dumps(annotations))
    with pytest.raises(InvalidArgumentError, match="renamed.*name their classes differently.*something_else"):
        DatasetSource([PileDataset(data, split="train"), PileDataset(renamed)], seed=0)
    with pytest.raises(InvalidArgumentError, match="at least one dataset"):
        DatasetSource([], seed=0)


def test_train_command_trains_on_several_data_folders(data: Path, tmp_path: Path) -> None:
    other = write_splits(tmp_path / "other", seed=5, train=3, val=1)
    assert main(["train", "--data", str(data), str(other), "--out", str(tmp_path / "run"), "--iters", "1",
                 "--val-every", "1", "--base-width", "8", "--rois-per-image", "16", "--no-progress",
                 "--precision", "fp32"]) == 0
    record = json.loads((tmp_path / "run" / "train.json").read_text())
    assert record["data"]["images"] == 7 and len(record["data"]["annotations"]) == 2
    assert record["val"]["annotations"] == str(data / "val" / "annotations.json")  # the first folder's val split


def test_color_jitter_changes_the_images_not_the_masks_and_resumes_old_runs(data: Path, tmp_path: Path) -> None:
    from pilepick.segment.trainer import _batch

    source = DatasetSource(PileDataset(data, split="train"), 0)
    plain_images, plain_targets = _batch(source, quick(), 1)
    images, targets = _batch(source, quick(color_jitter=0.3), 1)
    again, _ = _batch(source, quick(color_jitter=0.3), 1)
    for p, j, k in zip(plain_images, images, again):
        assert not torch.equal(p, j) and torch.equal(j, k)
    for p, j in zip(plain_targets, targets):
        assert p.keys() == j.keys()
        assert all(torch.equal(p[key], j[key]) if isinstance(p[key], torch.Tensor) else p[key] == j[key] for key in p)
    for bad in (-0.5, 2.0, float("inf"), True):
        with pytest.raises(InvalidArgumentError, match="color_jitter"):
            quick(color_jitter=bad)
    # a run recorded before the option existed resumes (its train.json lacks the field)
    out = tmp_path / "old"
    run(data, out, quick(2, val_every=0))
    record = json.loads((out / "train.json").read_text())
    del record["train_config"]["color_jitter"]
    (out / "train.json").write_text(json.dumps(record))
    assert run(data, out, quick(2, val_every=0), resume=True).iterations == 2


def test_wholly_hidden_objects_can_be_left_out_of_the_training_targets(data: Path) -> None:
    from pilepick.data.dataset import keep_seen
    from pilepick.segment.trainer import _batch

    source = DatasetSource(PileDataset(data, split="train"), 0)
    (_, target), = [source.sample(0)]
    hidden = target["visible_masks"].clone()
    hidden[0] = 0  # the first object now has nothing in view (its amodal mask stays)
    target = {**target, "visible_masks": hidden}
    seen = target["visible_masks"].flatten(1).sum(1)
    kept = keep_seen(target, 1)
    assert kept["labels"].tolist() == target["labels"][1:].tolist()
    assert torch.equal(kept["boxes"], target["boxes"][1:]) and torch.equal(kept["occluded_masks"], target["occluded_masks"][1:])
    few = int(seen[1:].min())  # a threshold above the least-seen object drops it too
    assert len(keep_seen(target, few + 1)["labels"]) == int((seen >= few + 1).sum()) < len(kept["labels"])
    assert keep_seen(target, 0) is target
    plain = _batch(source, quick(), 0)[1]
    same = _batch(source, quick(min_visible_pixels=1), 0)[1]  # these samples have no hidden object
    assert all(torch.equal(a["labels"], b["labels"]) for a, b in zip(plain, same))
    fewer = _batch(source, quick(min_visible_pixels=10 ** 6), 0)[1]
    assert all(len(t["labels"]) == 0 for t in fewer)
    for bad in (-1, 1.5, True):
        with pytest.raises(InvalidArgumentError, match="min_visible_pixels"):
            quick(min_visible_pixels=bad)


def test_the_training_images_size_is_recorded_with_the_weights(data: Path, tmp_path: Path) -> None:
    dataset = PileDataset(data, split="train")
    image = dataset.annotations.images[0]
    assert DatasetSource(dataset, 0).describe()["image_size"] == [image.width, image.height]
    out = tmp_path / "sized"
    run(data, out, quick(1, val_every=0))
    assert load_weights(out / "best.pt")[2]["data"]["image_size"] == [image.width, image.height]


def test_resume_in_a_folder_without_a_checkpoint_is_refused(data: Path, tmp_path: Path) -> None:
    with pytest.raises(InvalidArgumentError, match="holds no checkpoint.pt; no run was started there"):
        run(data, tmp_path / "empty", quick(1, val_every=0), resume=True)
    assert not (tmp_path / "empty").exists()  # nothing started
    stopped = tmp_path / "stopped"  # a run killed before its first checkpoint: its train.json only
    run(data, stopped, quick(1, val_every=0))
    (stopped / "checkpoint.pt").unlink()
    with pytest.raises(InvalidArgumentError, match="before its first checkpoint: start it again with overwrite"):
        run(data, stopped, quick(1, val_every=0), resume=True)


def test_a_warm_up_longer_than_the_run_warns_once_with_the_learning_rate_reached(data: Path, tmp_path: Path) -> None:
    with pytest.warns(UserWarning) as caught:
        run(data, tmp_path / "short", quick(2, val_every=0, sgd=SGDConfig(lr=0.01, warmup_iters=100)))
    short = [w for w in caught if "warm-up" in str(w.message)]
    assert len(short) == 1
    assert "warm-up (100 iterations) is longer than the run (2 iterations)" in str(short[0].message)
    assert "only reaches 0.0002 of its 0.01" in str(short[0].message) and "--warmup" in str(short[0].message)


def test_train_command_warns_of_the_short_warm_up_in_one_line(data: Path, tmp_path: Path, capsys) -> None:
    assert main(["train", "--data", str(data), "--out", str(tmp_path / "cli"), "--iters", "1", "--val-every", "1",
                 "--base-width", "8", "--rois-per-image", "16", "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "pilepick train: warning: the warm-up (100 iterations) is longer than the run (1 iterations)" in err
    assert "Traceback" not in err and "warnings.warn" not in err
