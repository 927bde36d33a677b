"""``EnvConfig.subset``: piles drawn from a few classes of the set, with their class ids kept."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import pytest

import pilepick  # noqa: F401  (registers PilePick-v0)
from pilepick.bench.episode import BenchConfig
from pilepick.cli import main
from pilepick.core.errors import InvalidArgumentError, UnknownNameError
from pilepick.env.pilepick_env import EnvConfig, PilePickEnv

NAMES = ("avery_binder", "balloons", "band_aid_tape", "bath_sponge", "crayons", "duct_tape")
SMALL = {"robot": "floating", "width": 96, "height": 72, "num_objects": 4}


def test_piles_hold_only_the_subset_with_the_set_ids(catalog) -> None:
    env = PilePickEnv(EnvConfig(subset=NAMES, **SMALL))
    assert set(env.catalog.names) == set(NAMES)
    assert {m.name: m.class_id for m in env.catalog} == {n: catalog.get(n).class_id for n in NAMES}
    seen: set[str] = set()
    for seed in range(6):
        obs, info = env.reset(seed=seed)
        names = info["ground_truth"].names
        assert set(names) <= set(NAMES) and len(names) == 4
        assert catalog.by_class_id(int(obs["target"])).name in names
        seen |= set(names)
    assert len(seen) > 4  # the draw varies over the subset, not a fixed four
    env.close()


def test_without_a_subset_the_piles_are_unchanged() -> None:
    a, b = PilePickEnv(EnvConfig(**SMALL)), PilePickEnv(EnvConfig(subset=None, **SMALL))
    assert a.reset(seed=5)[1]["ground_truth"].names == b.reset(seed=5)[1]["ground_truth"].names
    a.close(), b.close()


def test_gym_make_takes_a_list_and_the_reset_options_stay_inside_it() -> None:
    env = gym.make("PilePick-v0", subset=list(NAMES), **SMALL)
    assert env.unwrapped.config.subset == NAMES
    with pytest.raises(UnknownNameError, match="windex"):
        env.reset(seed=0, options={"classes": ["crayons", "windex"]})
    _, info = env.reset(seed=0, options={"classes": ["crayons", "balloons"], "target": "crayons"})
    assert sorted(info["ground_truth"].names) == ["balloons", "crayons"]
    env.close()


@pytest.mark.parametrize("subset, error, message", [
    ((), InvalidArgumentError, "non-empty tuple of class names"),
    ("crayons", InvalidArgumentError, "non-empty tuple of class names"),
    (("crayons", 3), InvalidArgumentError, "non-empty tuple of class names"),
    (("crayons", "crayons"), InvalidArgumentError, "names a class twice"),
])
def test_bad_subsets_are_refused_by_the_config(subset, error, message) -> None:
    with pytest.raises(error, match=message):
        EnvConfig(subset=subset)


def test_an_unknown_name_or_too_small_a_subset_is_refused_by_the_env() -> None:
    with pytest.raises(UnknownNameError, match="crayon'; did you mean 'crayons'"):
        PilePickEnv(EnvConfig(subset=("crayon", "balloons"), **SMALL))
    with pytest.raises(InvalidArgumentError, match="num_objects 4 exceeds the 2 classes of subset"):
        PilePickEnv(EnvConfig(subset=("crayons", "balloons"), **SMALL))
    PilePickEnv(EnvConfig(subset=("crayons", "balloons"), allow_duplicates=True, **SMALL)).close()


def test_bench_config_checks_the_subset_up_front() -> None:
    with pytest.raises(InvalidArgumentError, match="num_objects 10 exceeds the 1 classes"):
        BenchConfig(subset=("crayons",))
    assert BenchConfig(subset=list(NAMES), num_objects=4).subset == NAMES


def test_cli_bench_classes_runs_on_the_subset_and_refuses_bad_names(tmp_path: Path, capsys) -> None:
    out = tmp_path / "bench"
    assert main(["bench", "--classes", "crayons,nope", "--num-objects", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "unknown object name 'nope'" in err and "Traceback" not in err and not out.exists()
    assert main(["bench", "--classes", " , ", "--out", str(out)]) == 2
    assert "--classes ' , ' names no class" in capsys.readouterr().err
    argv = ["bench", "--classes", ",".join(NAMES), "--num-objects", "4", "--policies", "greedy", "--episodes", "2",
            "--robot", "floating", "--difficulty", "any", "--workers", "1", "--no-gifs", "--out", str(out)]
    assert main(argv) == 0
    results = json.loads((out / "results.json").read_text())
    assert tuple(results["config"]["subset"]) == NAMES
    assert {row["target"] for row in results["episodes"]} <= set(NAMES)


def test_a_model_of_the_whole_set_perceives_piles_of_a_subset() -> None:
    from pilepick.perception.learned import LearnedPerception

    env = PilePickEnv(EnvConfig(subset=NAMES, **SMALL))
    obs, info = env.reset(seed=1)
    assert len(info["catalog"]["classes"]) == 40  # the perception is checked against the whole set
    LearnedPerception().perceive(obs, info)  # the shipped 40-class weights: no CatalogMismatchError
    BenchConfig(subset=NAMES, num_objects=4, perception="relook")  # nor up front
    env.close()
