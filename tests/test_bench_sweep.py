from __future__ import annotations

import json

import pytest

from pilepick.bench.sweep import SweepGrid, grid_from_mapping, load_grid, run_sweep
from pilepick.cli import main
from pilepick.core.errors import AssetFileError, InvalidArgumentError, UnknownNameError

def _untimed(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k != "wall_time_per_episode"}


SMALL = dict(policies=("greedy", "occlusion"), num_objects=(4, 5), robot=("floating",), episodes=1, seed=3)


def test_a_grid_with_an_unknown_name_is_rejected_before_anything_runs(tmp_path):
    with pytest.raises(UnknownNameError, match="magic"):
        SweepGrid(policies=("greedy", "magic"))
    with pytest.raises(UnknownNameError, match="xray"):
        SweepGrid(perception=("oracle", "xray"))
    with pytest.raises(UnknownNameError, match="wheeled"):
        SweepGrid(robot=("wheeled",))
    with pytest.raises(InvalidArgumentError, match="distinct"):
        SweepGrid(num_objects=(4, 4))
    with pytest.raises(InvalidArgumentError, match="colour"):
        grid_from_mapping({"colour": ["red"]})
    out = tmp_path / "sweep"
    assert main(["sweep", "--policies", "greedy,magic", "--out", str(out)]) == 2
    assert not out.exists()  # nothing ran, nothing written


def test_grid_files(tmp_path):
    (tmp_path / "grid.yaml").write_text("policies: [greedy, occlusion]\nnum_objects: 6\nepisodes: 3\n")
    (tmp_path / "grid.json").write_text(json.dumps({"policies": ["greedy", "occlusion"], "num_objects": [6],
                                                    "episodes": 3}))
    assert load_grid(tmp_path / "grid.yaml") == load_grid(tmp_path / "grid.json")
    assert load_grid(tmp_path / "grid.yaml").num_objects == (6,)
    with pytest.raises(AssetFileError):
        load_grid(tmp_path / "missing.yaml")


def test_a_sweep_writes_one_table_and_one_plot_and_resumes(tmp_path):
    grid = SweepGrid(**SMALL)
    first = run_sweep(grid, tmp_path, workers=1, progress=False)
    assert len(first.ran) == 4 and not first.skipped
    assert (tmp_path / "sweep.png").stat().st_size > 1000
    table = (tmp_path / "sweep.md").read_text()
    assert table.count("| greedy |") == 2 and table.count("| occlusion |") == 2
    # Finished cells are skipped; a missing cell is run again, with the same result.
    (tmp_path / "cells" / "occlusion_n5_occluded_oracle_floating.json").unlink()
    again = run_sweep(grid, tmp_path, workers=1, progress=False)
    assert again.ran == ["occlusion_n5_occluded_oracle_floating"] and len(again.skipped) == 3
    assert [_untimed(s) for s in again.summaries] == [_untimed(s) for s in first.summaries]
    # A cell run with another config (more episodes) is not taken as finished.
    more = run_sweep(SweepGrid(**{**SMALL, "policies": ("greedy",), "episodes": 2}), tmp_path, workers=1,
                     progress=False)
    assert more.ran == ["greedy_n4_occluded_oracle_floating", "greedy_n5_occluded_oracle_floating"]
    assert [s["episodes"] for s in more.summaries] == [2, 2]


def test_a_grid_takes_perceptions_with_their_settings_as_specs(tmp_path, capsys):
    (tmp_path / "grid.yaml").write_text("policies: [greedy, 'occlusion:dig=highest']\n"
                                        "perception: [oracle, 'relook:proposals=200,score_threshold=0.3']\n")
    grid = load_grid(tmp_path / "grid.yaml")
    assert grid.perception == ("oracle", "relook:proposals=200,score_threshold=0.3")
    assert [c.perception for c in grid.cells()] == ["oracle"] * 2 + ["relook:proposals=200,score_threshold=0.3"] * 2
    with pytest.raises(InvalidArgumentError, match="proposals='many'"):
        SweepGrid(perception=("relook:proposals=many",))
    from pilepick.cli import build_parser
    from pilepick.cli.sweep import grid_of

    args = build_parser().parse_args(["sweep", "--perception", "oracle,relook:proposals=200,score_threshold=0.3",
                                      "--policies", "greedy,occlusion:surface=top,filters=1"])
    grid = grid_of(args)
    assert grid.perception == ("oracle", "relook:proposals=200,score_threshold=0.3")
    assert grid.policies == ("greedy", "occlusion:surface=top,filters=1")
    assert main(["sweep", "--perception", "relook:colour=red", "--out", str(tmp_path / "out")]) == 2
    assert "'colour' in 'relook:colour=red'" in capsys.readouterr().err


def test_every_value_of_a_grid_is_typed_and_counted_before_anything_runs(tmp_path):
    from pilepick.policies.registry import check_distinct_policies
    from pilepick.core.errors import CorruptFileError

    for bad, words in (({"num_objects": (3.5,)}, "num_objects must be a whole number >= 1, got 3.5"),
                       ({"num_objects": (True,)}, "got True"), ({"seed": "zero"}, "seed must be a whole number"),
                       ({"episodes": 0}, "episodes must be a whole number >= 1"),
                       ({"difficulty": (1,)}, "difficulty must be names (text), got 1"),
                       ({"policies": ()}, "policies must list one or more values"),
                       ({"episodes": 100_000}, "the grid's 200,000 episodes (2 cells x 100,000) exceed 100,000")):
        with pytest.raises(InvalidArgumentError, match="grid") as err:
            SweepGrid(**bad)
        assert words in str(err.value)
    with pytest.raises(InvalidArgumentError, match="hold one policy twice"):
        check_distinct_policies("policies", ("occlusion:surface=top,filters=1", "occlusion:filters=1,surface=top"))
    (tmp_path / "bad.yaml").write_text("episodes: [1\n")
    with pytest.raises(CorruptFileError, match=r"bad.yaml cannot be read: .*\(line 2, column 1\)"):
        load_grid(tmp_path / "bad.yaml")
    (tmp_path / "seed.yaml").write_text("seed: zero\n")
    with pytest.raises(InvalidArgumentError, match="seed.yaml: grid seed must be a whole number >= 0, got 'zero'"):
        load_grid(tmp_path / "seed.yaml")
