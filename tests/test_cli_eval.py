"""``pilepick eval``: the weights' classes are checked against the dataset's, as bench checks them."""

from __future__ import annotations

from pathlib import Path

import pytest
from segment_helpers import tiny_config, write_splits

from pilepick.cli import main
from pilepick.segment.model import build_model
from pilepick.segment.weights import save_weights


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Ellipse scenes whose classes are 1-3 colour1 .. colour3."""
    return write_splits(tmp_path_factory.mktemp("ellipses"), seed=1, train=1, val=1)


def test_weights_naming_the_datasets_classes_otherwise_are_refused_before_predicting(data: Path, tmp_path: Path,
                                                                                     capsys) -> None:
    model = build_model(tiny_config(), seed=0)
    other = save_weights(tmp_path / "other.pt", model, classes={1: "colour1", 2: "colour3", 3: "colour2"})
    assert main(["eval", "--weights", str(other), "--data", str(data), "--split", "val", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "pilepick eval: error: weights" in err and "the dataset" in err and "2: 'colour3' != 'colour2'" in err
    assert "Traceback" not in err


def test_weights_of_the_same_classes_or_some_of_them_are_scored(data: Path, tmp_path: Path, capsys) -> None:
    model = build_model(tiny_config(), seed=0)
    same = save_weights(tmp_path / "same.pt", model, classes={1: "colour1", 2: "colour2", 3: "colour3"})
    assert main(["eval", "--weights", str(same), "--data", str(data), "--split", "val", "--json",
                 "--no-progress"]) == 0
    fewer = save_weights(tmp_path / "fewer.pt", model, classes={1: "colour1"})  # ids the data lacks: not checked
    assert main(["eval", "--weights", str(fewer), "--data", str(data), "--split", "val", "--json",
                 "--no-progress"]) == 0
