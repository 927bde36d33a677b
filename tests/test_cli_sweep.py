"""``pilepick sweep`` on the command line: the README's example, grid files, counts; every grid is
checked whole before any episode runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pilepick import cli
from pilepick.cli import main
from pilepick.cli.sweep import grid_of

#: The README's sweep example (docs: "pilepick sweep --policies greedy,height,occlusion --num-objects 6,10,14 ...").
README_EXAMPLE = ["sweep", "--policies", "greedy,height,occlusion", "--num-objects", "6,10,14", "--difficulty",
                  "any,occluded", "--perception", "oracle", "--robot", "floating", "--episodes", "40", "--out",
                  "out/sweep"]


def _error(capsys: pytest.CaptureFixture) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


def test_the_readme_example_parses_and_makes_its_grid():
    args = cli.build_parser().parse_args(README_EXAMPLE)
    assert cli.check_ranges(args) is None  # a list of counts, not compared as text
    grid = grid_of(args)
    assert grid.num_objects == (6, 10, 14) and grid.difficulty == ("any", "occluded") and grid.episodes == 40
    assert len(grid.cells()) == 3 * 3 * 2


def test_sweep_num_objects_runs(tmp_path: Path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "--num-objects", "3", "--policies", "greedy", "--episodes", "1", "--workers", "1",
                 "--no-progress", "--out", str(out)]) == 0
    assert json.loads((out / "cells" / "greedy_n3_occluded_oracle_floating.json").read_text())["summary"]
    assert "ran 1 cells" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["--num-objects", "0,6"], "--num-objects 0 must be >= 1"),
    (["--num-objects", "3.5"], None),  # a usage error (argparse)
    (["--num-objects", "ten"], None),
    (["--episodes", "40000", "--num-objects", "6,10"], "the grid's 160,000 episodes (4 cells x 40,000) exceed 100,000"),
    (["--policies", "greedy,occlusion,greedy"], "distinct"),
])
def test_bad_counts_and_lists_exit_2_before_anything_runs(tmp_path: Path, capsys, argv, message):
    out = tmp_path / "sweep"
    if message is None:
        with pytest.raises(SystemExit) as exc:
            main(["sweep", *argv, "--out", str(out)])
        assert exc.value.code == 2 and "expected a comma-separated list of whole numbers" in _error(capsys)
    else:
        assert main(["sweep", *argv, "--out", str(out)]) == 2
        assert message in _error(capsys)
    assert not out.exists()


@pytest.mark.parametrize("name, text, message", [
    ("syntax.yaml", "policies: [greedy\nepisodes: 2\n", "sweep grid file {path} cannot be read: "),
    ("tag.yaml", "seed: !!python/object/apply:os.system [echo hi]\n", "could not determine a constructor for the tag"),
    ("seed.json", '{"seed": "zero"}', "grid seed must be a whole number >= 0, got 'zero'"),
    ("count.json", '{"num_objects": "ten"}', "grid num_objects must be a whole number >= 1, got 'ten'"),
    ("fraction.json", '{"num_objects": [3.5]}', "grid num_objects must be a whole number >= 1, got 3.5"),
    ("episodes.yaml", "episodes: true\n", "grid episodes must be a whole number >= 1, got True"),
    ("names.yaml", "robot: [[floating]]\n", "grid robot must be names (text), got ['floating']"),
    ("list.json", "[3.5]", "must hold a mapping"),
    ("binary.json", b"\xff\xfe\x00", "cannot be read"),
])
def test_bad_grid_files_exit_2_naming_the_file_before_any_episode(tmp_path: Path, capsys, name, text, message):
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    out = tmp_path / "sweep"
    assert main(["sweep", "--grid", str(path), "--out", str(out)]) == 2
    err = _error(capsys)
    assert message.format(path=path) in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()  # refused before anything ran or was written
