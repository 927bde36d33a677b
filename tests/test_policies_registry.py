"""Tests for pilepick.policies.registry: policies by spec string, registered ones, a user's class by
``module:Class`` and an installed distribution's entry point."""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import pytest

from pilepick.core.errors import InvalidArgumentError, UnknownNameError
from pilepick.policies.baselines import GreedyPolicy
from pilepick.policies.planner import OcclusionPolicy
from pilepick.policies.registry import POLICIES, make_policy, parse_policy_spec, register_policy

USER_MODULE = '''
from pilepick.policies.baselines import GreedyPolicy


class Careful(GreedyPolicy):
    name = "careful"

    def __init__(self, patience=1, **options):
        super().__init__(**options)
        self.patience = patience


class NotAPolicy:
    pass
'''


@pytest.fixture()
def user_module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    """A module ``userpolicies`` on sys.path holding a Policy subclass and a class that is not one."""
    (tmp_path / "userpolicies.py").write_text(textwrap.dedent(USER_MODULE))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "userpolicies", raising=False)
    return "userpolicies"


def test_policy_specs_parse_and_bad_ones_are_named():
    assert parse_policy_spec("occlusion:surface=top,filters=1,target_gate=0.3") == (
        "occlusion", {"surface": "top", "filters": True, "target_gate": 0.3})
    policy = make_policy("occlusion:max_depth=2,filters=0")
    assert isinstance(policy, OcclusionPolicy) and policy.max_depth == 2 and not policy.filters
    assert make_policy("greedy:surface=top").surface == "top"
    with pytest.raises(UnknownNameError, match="nope"):
        make_policy("nope")
    with pytest.raises(UnknownNameError, match="colour"):
        make_policy("occlusion:colour=red")
    with pytest.raises(InvalidArgumentError, match="max_depth"):
        make_policy("occlusion:max_depth=two")
    with pytest.raises(InvalidArgumentError, match="greedy"):
        make_policy("greedy:target_gate=0.3")
    with pytest.raises(InvalidArgumentError, match="surface"):
        make_policy("height:surface=lowest")
    with pytest.raises(InvalidArgumentError, match="filters=.*maybe"):
        make_policy("greedy:filters=maybe")
    with pytest.raises(InvalidArgumentError, match="'dig' in 'occlusion:dig' is not KEY=VALUE"):
        make_policy("occlusion:dig")  # a known name: a malformed option, not a class path


def test_unknown_policy_names_the_name_and_the_choices():
    with pytest.raises(UnknownNameError, match=r"'sideways'.*\['greedy', 'height', 'occlusion', 'random'\]"
                                               r".*module\.path:ClassName"):
        make_policy("sideways")


def test_the_spec_is_kept_as_given():
    assert make_policy("occlusion:dig=highest").spec == "occlusion:dig=highest"
    assert make_policy("greedy").spec == "greedy"


def test_a_registered_policy_is_made_by_name_with_any_options():
    made = []

    def factory(**options):
        made.append(options)
        return GreedyPolicy(surface=options.get("surface", "auto"))

    register_policy("mine", factory)
    try:
        policy = make_policy("mine:surface=top,depth=3,label=x,off=none")
        assert isinstance(policy, GreedyPolicy) and policy.surface == "top" and policy.spec.startswith("mine:")
        assert made == [{"surface": "top", "depth": 3, "label": "x", "off": None}]  # unknown keys as literals
    finally:
        del POLICIES["mine"]
    with pytest.raises(InvalidArgumentError, match="name"):
        register_policy("a:b", factory)
    with pytest.raises(InvalidArgumentError, match="not callable"):
        register_policy("mine", 3)  # type: ignore[arg-type]


def test_a_registered_factory_must_build_a_policy():
    register_policy("broken", lambda **options: "not a policy")
    try:
        with pytest.raises(InvalidArgumentError, match="'broken' built a str, not a Policy"):
            make_policy("broken")
    finally:
        del POLICIES["broken"]


def test_a_users_class_is_imported_from_its_module(user_module: str):
    policy = make_policy(f"{user_module}:Careful")
    assert type(policy).__name__ == "Careful" and policy.patience == 1 and policy.spec == f"{user_module}:Careful"
    policy = make_policy(f"{user_module}:Careful:patience=4,surface=top")
    assert policy.patience == 4 and policy.surface == "top"
    assert parse_policy_spec(f"{user_module}:Careful:patience=4") == (f"{user_module}:Careful", {"patience": 4})
    with pytest.raises(InvalidArgumentError, match=f"'{user_module}:NotAPolicy'.*not a subclass of "
                                                   "pilepick.policies.base.Policy"):
        make_policy(f"{user_module}:NotAPolicy")
    with pytest.raises(UnknownNameError, match="has no 'Missing'"):
        make_policy(f"{user_module}:Missing")
    with pytest.raises(UnknownNameError, match="cannot import module 'no_such_module_here'"):
        make_policy("no_such_module_here:Policy")
    with pytest.raises(InvalidArgumentError, match="does not take the options"):
        make_policy(f"{user_module}:Careful:colour=red")


def test_an_installed_entry_point_is_found_by_name(user_module: str, tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch):
    dist = tmp_path / "userpolicies_dist-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: userpolicies-dist\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[pilepick.policies]\ncareful = userpolicies:Careful\n"
                                           "wrong = userpolicies:NotAPolicy\n")
    policy = make_policy("careful:patience=2")
    assert type(policy).__name__ == "Careful" and policy.patience == 2 and policy.spec == "careful:patience=2"
    with pytest.raises(InvalidArgumentError, match="not a subclass"):
        make_policy("wrong")
    with pytest.raises(UnknownNameError, match=r"entry points 'pilepick.policies': \['careful', 'wrong'\]"):
        make_policy("sideways")
