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
