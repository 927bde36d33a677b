"""Learned perception: the relook segmenter's visible and occluded masks, from RGB alone."""

from __future__ import annotations

from pathlib import Path

from pilepick.perception.base import Perceived, Perception


class LearnedPerception(Perception):
    """Instances predicted by a segmenter from the observation's ``rgb`` (no privileged info).

    Args:
        weights: A weights file written by :func:`pilepick.segment.weights.save_weights`; a missing
            or corrupt file raises an error that says how to train or where to put one.
        score_threshold: Detections below this score are dropped.
    """

    name = "learned"

    def __init__(self, weights: Path | str, score_threshold: float = 0.5) -> None:
        from pilepick.segment.weights import load_weights  # torch is imported only when used

        self.model, self.config, self.metadata = load_weights(weights)
        self.score_threshold = score_threshold

    def perceive(self, observation: dict, info: dict) -> Perceived:
        from pilepick.segment.model import predict_perceived

        return predict_perceived(self.model, observation["rgb"], score_threshold=self.score_threshold)
