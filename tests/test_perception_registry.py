from __future__ import annotations

import pytest

from pilepick.errors import AssetFileError, InvalidArgumentError, UnknownNameError
from pilepick.perception import OraclePerception, Perception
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
        name = "blind"

        def perceive(self, observation, info):  # pragma: no cover - not run here
            raise NotImplementedError

    register_perception("blind", PerceptionEntry(Blind))
    try:
        assert isinstance(make_perception("blind"), Blind)
        check_perception("blind")
    finally:
        del PERCEPTIONS["blind"]
    with pytest.raises(UnknownNameError):
        make_perception("blind")
