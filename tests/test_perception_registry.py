from __future__ import annotations

import numpy as np
import pytest

from pilepick.core.errors import AssetFileError, InvalidArgumentError, UnknownNameError
from pilepick.perception.base import Perception, perceived_from_masks
from pilepick.perception.oracle import OraclePerception
from pilepick.perception.learned import TARGET_SCORE_THRESHOLD
from pilepick.perception.registry import (PERCEPTIONS, PerceptionEntry, check_perception, make_perception,
                                          register_perception)


def test_names_and_options_are_checked_without_building(tmp_path):
    assert isinstance(make_perception("oracle"), OraclePerception)
    with pytest.raises(UnknownNameError, match="xray.*oracle"):
        check_perception("xray")
    with pytest.raises(InvalidArgumentError, match="learned"):
        check_perception("oracle", weights="w.pt")
    with pytest.raises(AssetFileError, match="pilepick train"):
        check_perception("relook", weights=str(tmp_path / "missing.pt"))
    with pytest.raises(InvalidArgumentError, match="target_score_threshold"):
        check_perception("relook", target_score_threshold=2.0)
    with pytest.raises(InvalidArgumentError, match="colour"):
        check_perception("relook", colour="red")
    check_perception("relook")  # the shipped weights exist; nothing is loaded


def test_the_learned_default_is_the_perception_s_own():
    learned = make_perception("relook", threads=1)
    assert learned.target_score_threshold == TARGET_SCORE_THRESHOLD


def test_a_perception_can_be_registered():
    class Blind(Perception):
        """Sees nothing: an empty perception of the observation's size."""

        name = "blind"

        def perceive(self, observation, info):
            h, w = observation["rgb"].shape[:2]
            return perceived_from_masks(np.zeros(0, np.int64), np.zeros(0), np.zeros((0, h, w), bool),
                                        np.zeros((0, h, w), bool))

    register_perception("blind", PerceptionEntry(Blind))
    try:
        blind = make_perception("blind")
        assert isinstance(blind, Blind)
        assert blind.perceive({"rgb": np.zeros((4, 6, 3), np.uint8)}, {}).instances == ()
        check_perception("blind")
    finally:
        del PERCEPTIONS["blind"]
    with pytest.raises(UnknownNameError):
        make_perception("blind")


USER_MODULE = '''
from pilepick.perception.oracle import OraclePerception


class Noisy(OraclePerception):
    name = "noisy"

    def __init__(self, noise=0.0, label="n"):
        self.noise, self.label = noise, label


class NotAPerception:
    pass
'''


@pytest.fixture()
def user_module(tmp_path, monkeypatch):
    """A module ``userperceptions`` on sys.path, and an installed distribution naming its class ``noisy``."""
    import sys

    (tmp_path / "userperceptions.py").write_text(USER_MODULE)
    dist = tmp_path / "userperceptions-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: userperceptions\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[pilepick.perceptions]\nnoisy = userperceptions:Noisy\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "userperceptions", raising=False)
    return "userperceptions"


def test_relook_settings_come_as_a_spec():
    from pilepick.perception.registry import parse_perception_spec, perception_entry

    spec = "relook:proposals=200,score_threshold=0.3,target_score_threshold=none,precision=bf16,find_target=0"
    assert parse_perception_spec(spec) == ("relook", {"proposals": 200, "score_threshold": 0.3,
                                                      "target_score_threshold": None, "precision": "bf16",
                                                      "find_target": False})
    check_perception(spec)
    assert "threads" in perception_entry(spec).options and "threads" not in perception_entry(spec).settings
    learned = make_perception("relook:score_threshold=0.9,target_score_threshold=0.5", threads=1)
    assert learned.score_threshold == 0.9 and learned.target_score_threshold == 0.5
    with pytest.raises(InvalidArgumentError, match=r"\['score_threshold'\] given both in the spec and as arguments"):
        make_perception("relook:score_threshold=0.9", score_threshold=0.5)
    with pytest.raises(InvalidArgumentError, match="own argument"):
        check_perception("relook:threads=4")


def test_a_users_perception_by_class_path_and_by_entry_point(user_module):
    by_path = make_perception(f"{user_module}:Noisy:noise=0.5,label=x")
    assert type(by_path).__name__ == "Noisy" and by_path.noise == 0.5 and by_path.label == "x"
    by_name = make_perception("noisy:noise=2")
    assert type(by_name).__name__ == "Noisy" and by_name.noise == 2
    check_perception("noisy")
    with pytest.raises(InvalidArgumentError, match="not a subclass of pilepick.perception.base.Perception"):
        check_perception(f"{user_module}:NotAPerception")
    with pytest.raises(UnknownNameError, match="'colour'"):
        check_perception("noisy:colour=red")
    with pytest.raises(UnknownNameError, match=r"entry points 'pilepick.perceptions': \['noisy'\]"):
        check_perception("xray")


def test_a_registered_name_must_fit_in_a_spec():
    with pytest.raises(InvalidArgumentError, match="name"):
        register_perception("a,b", PerceptionEntry(OraclePerception))
    with pytest.raises(InvalidArgumentError, match="PerceptionEntry"):
        register_perception("plain", OraclePerception)  # type: ignore[arg-type]
