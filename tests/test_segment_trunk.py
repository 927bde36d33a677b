"""Tests for pilepick.segment.trunk: conv1 .. res5 copied from one file, the heads left seeded."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from segment_helpers import tiny_config, write_splits

from pilepick.cli import main
from pilepick.core.errors import InvalidArgumentError
from pilepick.data.dataset import PileDataset
from pilepick.segment.factory import build_segmenter
from pilepick.segment.sources import DatasetSource
from pilepick.segment.trainer import TrainConfig, train
from pilepick.segment.step import SGDConfig
from pilepick.segment.trunk import load_trunk, trunk_state
from pilepick.segment.weights import save_weights


def _file(tmp_path: Path, variant: str, seed: int, num_classes: int = 3, **overrides: object) -> Path:
    config = tiny_config(variant, **overrides).replace(num_classes=num_classes)
    path = tmp_path / f"{variant}-{seed}.pt"
    save_weights(path, build_segmenter(config, seed=seed), config)
    return path


def _equal(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor], keys) -> bool:
    return all(torch.equal(a[k], b[k]) for k in keys)


def test_a_softmax_trunk_of_other_classes_starts_a_relook_model(tmp_path: Path) -> None:
    source = _file(tmp_path, "softmax", seed=5, num_classes=7)
    config = tiny_config("relook")
    model, fresh = build_segmenter(config, seed=0), build_segmenter(config, seed=0)
    described = load_trunk(model, config, source)
    assert described["parts"] == ["c4", "res5"] and described["variant"] == "softmax"
    assert described["num_classes"] == 7 and len(described["sha256"]) == 64
    given = trunk_state(build_segmenter(tiny_config("softmax").replace(num_classes=7), seed=5))
    assert _equal(trunk_state(model), given, given)  # the whole trunk is the file's
    own, seeded = model.state_dict(), fresh.state_dict()
    heads = [k for k in own if not k.startswith(("backbone.", "roi_heads.res5."))]
    assert heads and _equal(own, seeded, heads)  # RPN and heads: the seeded initialisation
    assert not _equal(own, seeded, [k for k in own if k.startswith("backbone.")])


def test_the_stock_peer_takes_conv1_to_res4_alone(tmp_path: Path) -> None:
    relook_file = _file(tmp_path, "relook", seed=5)
    peer_config = tiny_config("maskrcnn")
    peer = build_segmenter(peer_config, seed=0)
    assert load_trunk(peer, peer_config, relook_file)["parts"] == ["c4"]
    assert set(trunk_state(peer)) == {k for k in trunk_state(build_segmenter(tiny_config(), 0)) if k.startswith("c4.")}
    config = tiny_config("relook")
    model, fresh = build_segmenter(config, seed=0), build_segmenter(config, seed=0)
    assert load_trunk(model, config, _file(tmp_path, "maskrcnn", seed=5))["parts"] == ["c4"]  # a peer has no res5
    res5 = [k for k in model.state_dict() if k.startswith("roi_heads.res5.")]
    assert _equal(model.state_dict(), fresh.state_dict(), res5)


def test_other_trunk_settings_are_refused_by_name(tmp_path: Path) -> None:
    config = tiny_config("relook")
    with pytest.raises(InvalidArgumentError, match=r"have \{'base_width': 16\}, the model to train \{'base_width': 8\}"):
        load_trunk(build_segmenter(config, seed=0), config, _file(tmp_path, "softmax", 1, base_width=16))


def test_train_records_the_trunk_and_refuses_it_beside_init(tmp_path: Path) -> None:
    data = write_splits(tmp_path / "data", seed=3, train=2, val=1)
    trunk = _file(tmp_path, "softmax", seed=5, num_classes=7)
    config = TrainConfig(iters=1, batch_size=1, seed=0, sgd=SGDConfig(lr=0.01, warmup_iters=1), val_every=1,
                         checkpoint_every=1)
    source = DatasetSource(PileDataset(data, split="train"), 0)
    result = train(tmp_path / "run", tiny_config(), config, source, progress=False, init_trunk=trunk)
    assert result.iterations == 1
    record = json.loads((tmp_path / "run" / "train.json").read_text())
    assert record["init"]["trunk"]["weights"] == str(trunk) and record["init"]["trunk"]["parts"] == ["c4", "res5"]
    with pytest.raises(InvalidArgumentError, match="not both"):
        train(tmp_path / "run2", tiny_config(), config, source, progress=False, init=trunk, init_trunk=trunk)


def test_cli_init_trunk(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = write_splits(tmp_path / "data", seed=3, train=2, val=1)
    out = tmp_path / "run"
    trunk = _file(tmp_path, "relook", seed=5)
    args = ["train", "--model", "softmax", "--data", str(data), "--out", str(out), "--iters", "1", "--batch-size", "1",
            "--warmup", "1", "--val-every", "1", "--threads", "1", "--no-progress", "--base-width", "8",
            "--min-size", "64", "--max-size", "64", "--anchor-sizes", "16,32,64"]
    assert main([*args, "--init-trunk", str(tmp_path / "missing.pt")]) == 2
    assert "missing.pt" in capsys.readouterr().err
    assert main([*args, "--init-trunk", str(trunk)]) == 0
    assert json.loads((out / "train.json").read_text())["init"]["trunk"]["variant"] == "relook"


# ----------------------------------------------------------------------------- the shipped trunk
TRUNK = Path(__file__).resolve().parents[1] / "assets" / "weights" / "trunk.pt"


def test_the_shipped_trunk_knows_none_of_the_tables_classes_and_starts_every_row() -> None:
    from pilepick.assets import load_catalog
    from pilepick.segment.config import SegmenterConfig
    from pilepick.segment.weights import load_weights

    _, config, metadata = load_weights(TRUNK)
    catalog = load_catalog()
    tables = set(catalog.names[:10])  # benchmarks/segment_tables.py's classes
    classes = {int(k): v for k, v in metadata["classes"].items()}
    assert sorted(classes) == list(range(11, 41)) and not tables & set(classes.values())
    assert classes == {m.class_id: m.name for m in catalog if m.name not in tables}
    assert config.variant == "softmax" and TRUNK.stat().st_size < 25 * 2**20
    for variant, parts in (("relook", ["c4", "res5"]), ("softmax_x2", ["c4", "res5"]), ("maskrcnn", ["c4"])):
        row = SegmenterConfig(variant=variant, num_classes=10)  # the tables' model: the default preset
        model = build_segmenter(row, seed=0)
        assert load_trunk(model, row, TRUNK)["parts"] == parts, variant
