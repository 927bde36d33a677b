"""``pilepick weights``: the float16 copy never replaces a file unless asked (--overwrite)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from segment_helpers import tiny_config

from pilepick.cli import main
from pilepick.segment.model import build_model
from pilepick.segment.weights import load_weights, save_weights


@pytest.fixture()
def weights(tmp_path: Path) -> Path:
    return save_weights(tmp_path / "w.pt", build_model(tiny_config(), seed=0))


def _dtypes(path: Path) -> set[torch.dtype]:
    return {t.dtype for t in torch.load(path, weights_only=True)["state_dict"].values() if t.is_floating_point()}


def test_half_onto_its_own_source_is_refused_unless_overwrite(weights: Path, capsys) -> None:
    before = weights.read_bytes()
    assert main(["weights", str(weights), "--half", str(weights)]) == 2
    err = capsys.readouterr().err
    assert "--half" in err and "is the source file: its float32 weights would be replaced" in err
    assert "--overwrite" in err and weights.read_bytes() == before
    assert main(["weights", str(weights), "--half", str(weights), "--overwrite"]) == 0
    assert _dtypes(weights) == {torch.float16} and load_weights(weights)[2]["half_of"]["weights"] == "w.pt"


def test_half_onto_an_existing_file_is_refused_unless_overwrite(weights: Path, tmp_path: Path, capsys) -> None:
    other = tmp_path / "other.pt"
    other.write_bytes(b"keep me")
    assert main(["weights", str(weights), "--half", str(other)]) == 2
    assert f"--half {other} already exists" in capsys.readouterr().err and other.read_bytes() == b"keep me"
    assert main(["weights", str(weights), "--half", str(other), "--overwrite"]) == 0
    assert _dtypes(other) == {torch.float16} and _dtypes(weights) == {torch.float32}
    assert main(["weights", str(weights), "--overwrite"]) == 2
    assert "--overwrite is only used with --half" in capsys.readouterr().err


@pytest.mark.parametrize("seconds, shown", [(3900.0, ", trained 1 h 05 min"), (125.0, ", trained 2 min"), (None, "")])
def test_the_description_gives_the_training_time(tmp_path: Path, capsys, seconds, shown) -> None:
    metadata = {} if seconds is None else {"train_seconds": seconds}
    path = save_weights(tmp_path / "w.pt", build_model(tiny_config(), seed=0), metadata=metadata)
    assert main(["weights", str(path)]) == 0
    line = capsys.readouterr().out.strip()
    assert line.endswith("val mPQ n/a" + shown)
