"""Perception: what a policy knows of the pile, from ground truth (oracle) or from a model."""

from pilepick.perception.base import Perceived, PerceivedInstance, Perception, perceived_from_masks
from pilepick.perception.learned import LearnedPerception
from pilepick.perception.oracle import OraclePerception
from pilepick.perception.registry import PERCEPTIONS, check_perception, make_perception

__all__ = ["Perceived", "PerceivedInstance", "Perception", "perceived_from_masks", "LearnedPerception",
           "OraclePerception", "PERCEPTIONS", "check_perception", "make_perception"]
