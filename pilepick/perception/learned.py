"""Learned perception: the relook segmenter's visible and occluded masks, from RGB alone."""

from __future__ import annotations

from pathlib import Path

from pilepick.assets.catalog import default_assets_dir
from pilepick.perception.base import Perceived, Perception
from pilepick.sim.occlusion import check_threshold

__all__ = ["DEFAULT_WEIGHTS_FILE", "TARGET_SCORE_THRESHOLD", "LearnedPerception", "default_weights_path"]

#: The shipped relook weights, relative to the assets folder (see assets/weights/MODEL_CARD.md).
DEFAULT_WEIGHTS_FILE = "weights/relook.pt"

#: Default score down to which target-class detections are kept. Chosen on 40 tuning episodes
#: (``pilepick bench --perception relook --policies occlusion --seed 1000``, shipped weights):
#: success 82 % at the PQ threshold 0.3, 85 % at 0.2, 88 % at 0.1 (oracle 92 %).
TARGET_SCORE_THRESHOLD = 0.1


def default_weights_path() -> Path:
    """``<assets>/weights/relook.pt``: the default relook weights for the committed catalog."""
    return default_assets_dir() / DEFAULT_WEIGHTS_FILE


class LearnedPerception(Perception):
    """Instances predicted by a segmenter from the observation's ``rgb`` (no privileged info).

    Args:
        weights: A weights file written by :func:`pilepick.segment.weights.save_weights`
            (default: :func:`default_weights_path`); a missing or corrupt file raises an error
            that says how to train one or where to put it.
        score_threshold: Detections below this score are dropped (default: the threshold
            stored with the weights, chosen on validation images by ``pilepick train``).
        threads: torch CPU threads for inference (None: leave torch's setting alone).
        target_score_threshold: detections of the observation's ``target`` class are kept down
            to this score (default :data:`TARGET_SCORE_THRESHOLD`; None: ``score_threshold``). A
            missed target costs the planner many picks and a false one costs one, so a searcher
            trusts weaker target detections.
    """

    def __init__(self, weights: Path | str | None = None, score_threshold: float | None = None,
                 threads: int | None = None, target_score_threshold: float | None = TARGET_SCORE_THRESHOLD
                 ) -> None:
        import torch  # torch is imported only when a learned perception is used

        from pilepick.segment.evaluation import stored_score_threshold
        from pilepick.segment.weights import load_weights

        if threads is not None:
            torch.set_num_threads(threads)
        self.weights = default_weights_path() if weights is None else Path(weights)
        self.model, self.config, self.metadata = load_weights(self.weights)
        self.score_threshold = stored_score_threshold(self.metadata) if score_threshold is None else score_threshold
        check_threshold("score_threshold", self.score_threshold)
        self.target_score_threshold = (self.score_threshold if target_score_threshold is None
                                       else check_threshold("target_score_threshold", target_score_threshold))
        self.name = self.config.variant

    def perceive(self, observation: dict, info: dict) -> Perceived:
        from pilepick.segment.model import predict_perceived

        target = observation.get("target")  # no target (e.g. plain images): one threshold
        lower = None if target is None else {int(target): min(self.score_threshold, self.target_score_threshold)}
        return predict_perceived(self.model, observation["rgb"], score_threshold=self.score_threshold,
                                 class_thresholds=lower)
