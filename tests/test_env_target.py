"""The target is unambiguous (its class is in the pile once), the reset options ``classes`` and
``num_objects`` are checked, and non-finite config values are refused."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest

from pilepick.core.errors import InvalidArgumentError, PileGenerationError, UnknownNameError
from pilepick.env import EnvConfig, PilePickEnv
from pilepick.env.target import choose_target, unique_classes
from pilepick.sim.ground_truth import InstanceTruth
from pilepick.sim.pile import choose_objects, make_pile

SMALL = dict(robot="floating", width=64, height=48)


def _instances(class_ids: list[int], rng: np.random.Generator) -> list[InstanceTruth]:
    """Instances of these classes, each visible or not and partly occluded at random (4 x 4 masks)."""
    out = []
    for k, cid in enumerate(class_ids):
        visible = np.zeros((4, 4), bool)
        occluded = np.zeros((4, 4), bool)
        visible[0, : int(rng.integers(0, 3))] = True
        occluded[1, : int(rng.integers(0, 4))] = True
        out.append(InstanceTruth(class_id=cid, visible=visible, occluded=occluded, index=k, name=f"c{cid}",
                                 pose=np.zeros(7)))
    return out


def _old_rule(instances: list[InstanceTruth], rng: np.random.Generator, difficulty: str) -> int | None:
    """The rule before targets had to be unique: any visible (or occluded enough) object."""
    eligible = [i for i in instances if i.visible.any() or difficulty == "occluded"]
    if difficulty == "occluded":
        eligible = [i for i in eligible if i.amodal.any() and i.occlusion_ratio >= 0.3]
    return None if not eligible else int(eligible[int(rng.integers(len(eligible)))].index)


@pytest.mark.parametrize("difficulty", ["any", "occluded"])
def test_the_target_class_is_in_the_pile_once_over_many_seeds(catalog, difficulty: str) -> None:
    """10-object piles of a 10-class set with duplicates (the issue's case: 61 % of the old
    targets had their class twice or more): never a repeated class now."""
    ten = catalog.subset(catalog.names[:10])
    old_ambiguous = chosen = 0
    for seed in range(2000):
        rng = np.random.default_rng(seed)
        ids = [o.class_id for o in choose_objects(rng, ten, 10, None, allow_duplicates=True)]
        instances = _instances(ids, rng)
        counts = Counter(ids)
        old = _old_rule(instances, np.random.default_rng(seed), difficulty)
        old_ambiguous += old is not None and counts[ids[old]] > 1
        new = choose_target(instances, np.random.default_rng(seed), difficulty=difficulty)
        if new is not None:
            chosen += 1
            assert counts[ids[new]] == 1, (seed, ids, new)
        else:  # no object of a class held once meets the difficulty
            singles = [i for i in instances if counts[i.class_id] == 1]
            if difficulty == "any":
                assert not any(i.visible.any() for i in singles)
            else:
                assert not any(i.amodal.any() and i.occlusion_ratio >= 0.3 for i in singles)
    assert old_ambiguous > 0.4 * 2000  # the bug this guards against was common
    assert chosen > 0.8 * 2000


def test_without_duplicates_the_draw_is_the_one_it_was(catalog) -> None:
    """Every class once (the default catalog without allow_duplicates): the same target from the
    same rng, so the project's episodes are unchanged."""
    for seed in range(500):
        rng = np.random.default_rng(seed)
        ids = [o.class_id for o in choose_objects(rng, catalog, 10, None, allow_duplicates=False)]
        instances = _instances(ids, rng)
        for difficulty in ("any", "occluded"):
            a, b = np.random.default_rng(seed), np.random.default_rng(seed)
            assert choose_target(instances, a, difficulty=difficulty) == _old_rule(instances, b, difficulty)
            assert a.integers(1 << 30) == b.integers(1 << 30)  # and the generator is left in the same state


def test_a_wanted_target_held_twice_is_refused() -> None:
    instances = _instances([3, 3, 5], np.random.default_rng(0))
    with pytest.raises(InvalidArgumentError, match=r"target 'three' is 2 objects of the pile.*in the pile once"):
        choose_target(instances, np.random.default_rng(0), wanted=3, wanted_label="three")
    with pytest.raises(InvalidArgumentError, match="not among the pile's classes"):
        choose_target(instances, np.random.default_rng(0), wanted=7)
    assert unique_classes([3, 3, 5, 6]) == {5, 6}


def test_env_targets_are_unique_over_seeds_with_duplicates(catalog) -> None:
    five = catalog.subset(catalog.names[:5])
    env = PilePickEnv(catalog=five, num_objects=7, allow_duplicates=True, **SMALL)
    try:
        for seed in range(12):
            obs, info = env.reset(seed=seed)
            ids = info["ground_truth"].class_ids.tolist()
            assert ids.count(int(obs["target"])) == 1, (seed, ids, int(obs["target"]))
    finally:
        env.close()


def test_env_refuses_piles_that_cannot_have_a_unique_target(catalog) -> None:
    env = PilePickEnv(catalog=catalog, allow_duplicates=True, **SMALL)
    with pytest.raises(InvalidArgumentError, match="hold no class once"):
        env.reset(seed=0, options={"classes": ["crayons", "crayons", "windex", "windex"]})
    with pytest.raises(InvalidArgumentError, match="'crayons' is 2 objects of the pile"):
        env.reset(seed=0, options={"classes": ["crayons", "crayons", "windex"], "target": "crayons"})
    one = catalog.subset(["crayons"])
    with pytest.raises(InvalidArgumentError, match="1-class set"):
        PilePickEnv(catalog=one, num_objects=3, allow_duplicates=True, **SMALL).reset(seed=0)
    obs, info = env.reset(seed=0, options={"classes": ["crayons", "crayons", "windex"]})
    assert int(obs["target"]) == catalog.get("windex").class_id  # the one class held once
    env.close()


def test_pile_generation_error_names_the_uniqueness_rule(catalog) -> None:
    two = catalog.subset(["crayons", "windex"])
    env = PilePickEnv(catalog=two, num_objects=4, allow_duplicates=True, max_pile_tries=1, **SMALL)
    failures = 0
    for seed in range(6):  # 4 objects of 2 classes: 2 + 2 (no class once) is one draw in ~3
        try:
            env.reset(seed=seed)
        except PileGenerationError as exc:
            failures += 1
            assert "whose class the pile held once" in str(exc)
    assert failures >= 1
    env.close()


# ----------------------------------------------------------------------- classes and num_objects
def test_one_class_name_or_id_is_a_one_object_pile(catalog) -> None:
    env = PilePickEnv(**SMALL)
    try:
        _, info = env.reset(seed=0, options={"classes": "crayons"})
        assert info["ground_truth"].names == ("crayons",)
        _, info = env.reset(seed=0, options={"classes": catalog.get("windex").class_id})
        assert info["ground_truth"].names == ("windex",)
        _, info = env.reset(seed=0, options={"classes": ("crayons", "windex"), "num_objects": 2})
        assert sorted(info["ground_truth"].names) == ["crayons", "windex"]
    finally:
        env.close()
    assert make_pile(0, classes="crayons", catalog=catalog).class_names == ("crayons",)  # the same rule


@pytest.mark.parametrize("options, message", [
    ({"classes": ["crayons", "windex"], "num_objects": 3}, r"num_objects 3 and classes \(2 given"),
    ({"classes": []}, "classes is empty"),
    ({"classes": {"crayons", "windex"}}, "classes must be a class name or id, or a list"),
    ({"classes": {"crayons": 1}}, "classes must be a class name or id, or a list"),
    ({"classes": ["crayons", 2.5]}, "neither a class name nor a class id"),
    ({"num_objects": "3"}, "num_objects '3' must be an integer"),
    ({"num_objects": 0}, "num_objects 0 must be an integer"),
    ({"target": True}, "neither a class name nor a class id"),
])
def test_bad_classes_and_num_objects_options_are_refused(options: dict, message: str) -> None:
    env = PilePickEnv(**SMALL)
    with pytest.raises(InvalidArgumentError, match=message):
        env.reset(seed=0, options=options)


def test_unknown_class_in_options_is_named() -> None:
    env = PilePickEnv(**SMALL)
    with pytest.raises(UnknownNameError, match="crayon"):
        env.reset(seed=0, options={"classes": "crayon"})
    with pytest.raises(UnknownNameError, match="crayon"):
        env.reset(seed=0, options={"target": "crayon"})


# ----------------------------------------------------------------------------- config values
@pytest.mark.parametrize("field, value", [
    ("pick_cost", math.nan), ("pick_cost", math.inf), ("success_reward", math.nan), ("order_penalty", -math.inf),
    ("pick_cost", "0.1"), ("occluded_ratio", math.nan), ("occluded_ratio", 1.5), ("num_objects", 2.5),
    ("max_pile_tries", 0), ("allow_duplicates", "yes"), ("privileged", 1),
])
def test_non_finite_and_mistyped_config_values_are_refused(field: str, value: object) -> None:
    with pytest.raises(InvalidArgumentError, match=field):
        EnvConfig(**{field: value})


def test_nan_pick_cost_never_reaches_a_reward() -> None:
    with pytest.raises(InvalidArgumentError, match="pick_cost must be a finite number, got nan"):
        PilePickEnv(pick_cost=float("nan"), **SMALL)
