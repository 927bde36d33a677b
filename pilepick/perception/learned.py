"""Learned perception: the relook segmenter's visible and occluded masks, from the observation's RGB
(and its depth, for weights trained with ``pilepick train --input rgbd``)."""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pilepick.assets.catalog import default_assets_dir
from pilepick.core.checks import check_bool, check_threshold
from pilepick.core.classes import class_mismatches, describe_classes
from pilepick.core.errors import CatalogMismatchError, InvalidArgumentError
from pilepick.perception.base import Perceived, Perception, perceived_from_masks

if TYPE_CHECKING:
    from pilepick.segment.config import SegmenterConfig
    from pilepick.segment.model import OcclusionMaskRCNN

__all__ = ["DEFAULT_WEIGHTS_FILE", "FIND_TARGET", "TARGET_SCORE_THRESHOLD", "LearnedPerception", "default_weights_path",
           "observation_depth", "predict_perceived"]

#: The shipped relook weights, relative to the assets folder (see assets/weights/MODEL_CARD.md).
DEFAULT_WEIGHTS_FILE = "weights/relook.pt"

#: Default score down to which target-class detections are kept. Chosen on 40 tuning episodes
#: (``pilepick bench --perception relook --policies occlusion --seed 1000``, shipped weights):
#: success 82 % at the PQ threshold 0.3, 85 % at 0.2, 88 % at 0.1 (oracle 92 %).
TARGET_SCORE_THRESHOLD = 0.1

#: Default of ``LearnedPerception(find_target=...)``.
FIND_TARGET = False


def default_weights_path() -> Path:
    """``<assets>/weights/relook.pt``: the default relook weights for the committed catalog."""
    return default_assets_dir() / DEFAULT_WEIGHTS_FILE


class LearnedPerception(Perception):
    """Instances predicted by a segmenter from the observation's ``rgb`` (no privileged info), and
    from its ``depth`` (``(H, W, 1)`` or ``(H, W)`` float metres) when the weights are RGB-D
    (``config.input == "rgbd"``); an RGB model never sees the depth.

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
        precision: the model's forward pass, ``"fp32"`` (default: every reported result) or
            ``"bf16"`` autocast (about 2x faster on a CPU with AVX-512 bf16 / AMX; see the README).
        find_target: always report the target class's most confident detection, and when the
            model detects none, the RoI scoring highest for it however low its score
            (:func:`~pilepick.segment.model.predict_image`'s ``find``): a searcher that is
            told the target is in the bin looks for its best guess. Relook models only.
        proposals: RPN proposals an image the box head scores (default: the weights',
            ``config.rpn_post_nms_test``, 100 for the shipped ones): more find more occluded
            objects and cost time (:func:`~pilepick.segment.factory.set_test_proposals`; the
            README measures 200).
        occluded_bias: added to the occluded mask logit before each pixel's argmax (default: the
            weights', ``config.occluded_logit_bias``, 0 for the shipped ones): > 0 gives larger
            occluded masks and fewer empty ones, the detections unchanged
            (:func:`~pilepick.segment.factory.set_occluded_bias`; the README measures it).
    """

    def __init__(self, weights: Path | str | None = None, score_threshold: float | None = None,
                 threads: int | None = None, target_score_threshold: float | None = TARGET_SCORE_THRESHOLD,
                 precision: str = "fp32", find_target: bool = FIND_TARGET, proposals: int | None = None,
                 occluded_bias: float | None = None) -> None:
        import torch  # torch is imported only when a learned perception is used

        from pilepick.segment.evaluation import stored_score_threshold
        from pilepick.segment.factory import set_occluded_bias, set_test_proposals
        from pilepick.segment.precision import check_precision
        from pilepick.segment.weights import load_weights

        self.precision = check_precision(precision)

        if threads is not None:
            torch.set_num_threads(threads)
        self.weights = default_weights_path() if weights is None else Path(weights)
        self.model, _, self.metadata = load_weights(self.weights)
        if proposals is not None:
            set_test_proposals(self.model, proposals)
        if occluded_bias is not None:
            set_occluded_bias(self.model, occluded_bias)
        self.score_threshold = stored_score_threshold(self.metadata) if score_threshold is None else score_threshold
        check_threshold("score_threshold", self.score_threshold)
        self.target_score_threshold = (self.score_threshold if target_score_threshold is None
                                       else check_threshold("target_score_threshold", target_score_threshold))
        self.name = self.config.variant
        if check_bool("find_target", find_target) and self.config.variant != "relook":
            raise InvalidArgumentError(f"find_target needs relook weights; {str(self.weights)!r} holds a "
                                       f"{self.config.variant!r} model")
        self.find_target = find_target
        self._checked: set[str] = set()
        self._sizes_warned: set[tuple[int, int]] = set()

    @property
    def config(self) -> SegmenterConfig:
        """The model's configuration (with the test-time ``proposals`` and ``occluded_bias`` asked for)."""
        return self.model.config

    @property
    def classes(self) -> dict[int, str] | None:
        """``{class id: name}`` the weights were trained on (None for weights saved without)."""
        from pilepick.segment.weights import weights_classes

        return weights_classes(self.metadata)

    def check_catalog(self, classes: Mapping[int, str], source: str = "the env's catalog") -> None:
        """Raise CatalogMismatchError unless every class the weights know has the same name in
        ``classes`` (``{class id: name}``, e.g. ``Catalog.classes``); ``source`` names them.

        Weights saved without their classes (older files) cannot be checked and pass.
        """
        check_weights_classes(self.weights, self.classes, classes, source)

    @property
    def image_size(self) -> tuple[int, int] | None:
        """(width, height) of the images the weights were trained on, pixels (None when the
        weights do not record one: files from before December 20, or mixed sizes)."""
        size = (self.metadata.get("data") or {}).get("image_size")
        return None if size is None else (int(size[0]), int(size[1]))

    def _check_size(self, rgb: np.ndarray) -> None:
        """Warn once per size when the observation's image is not the training images' size: the
        model still runs (it resizes every image), but less accurately (the shipped weights lose
        2.4 points of test mPQ on 640 x 480 renders of their 320 x 240 piles)."""
        size = (int(rgb.shape[1]), int(rgb.shape[0]))
        trained = self.image_size
        if trained is not None and size != trained and size not in self._sizes_warned:
            self._sizes_warned.add(size)
            warnings.warn(f"weights {str(self.weights)!r} were trained on {trained[0]}x{trained[1]} images; this "
                          f"observation is {size[0]}x{size[1]}: expect lower accuracy, or train on images of "
                          "this size (pilepick dataset sim --width --height)", stacklevel=3)

    def perceive(self, observation: dict, info: dict) -> Perceived:
        self._check_size(np.asarray(observation["rgb"]))
        catalog = info.get("catalog") if isinstance(info, dict) else None
        if catalog is not None and catalog["fingerprint"] not in self._checked:
            self.check_catalog(catalog["classes"], f"the env's catalog {catalog['root']!r}")
            self._checked.add(catalog["fingerprint"])
        target = observation.get("target")  # no target (e.g. plain images): one threshold
        lower = None if target is None else {int(target): min(self.score_threshold, self.target_score_threshold)}
        depth = observation_depth(observation) if self.config.input == "rgbd" else None
        find = (int(target),) if self.find_target and target is not None else ()
        return predict_perceived(self.model, observation["rgb"], depth, score_threshold=self.score_threshold,
                                 class_thresholds=lower, precision=self.precision, find=find)


def observation_depth(observation: Mapping) -> np.ndarray:
    """The observation's depth as ``(H, W)`` float metres (the env gives ``(H, W, 1)`` float32)."""
    depth = observation.get("depth")
    if depth is None:
        raise InvalidArgumentError("the weights take RGB-D input (config.input 'rgbd'), but the observation has "
                                   "no 'depth'; expected an (H, W, 1) or (H, W) float array in metres")
    depth = np.asarray(depth)
    return depth[..., 0] if depth.ndim == 3 and depth.shape[2] == 1 else depth


def check_weights_classes(weights: Path | str, own: Mapping[int, str] | None, classes: Mapping[int, str],
                          source: str) -> None:
    """CatalogMismatchError naming both class sets when ``own`` (the classes of ``weights``; None:
    unknown, not checked) names an id differently from ``classes``."""
    wrong = [] if own is None else class_mismatches(own, classes)
    if wrong:
        assert own is not None
        raise CatalogMismatchError(
            f"weights {str(weights)!r} were trained on {describe_classes(own, 'their classes')}, which "
            f"{describe_classes(classes, source)} names differently: {', '.join(wrong[:5])}"
            f"{' ...' if len(wrong) > 5 else ''}; use weights trained on these objects (pilepick train "
            "--objects DIR) or the objects the weights were trained on")


def predict_perceived(model: OcclusionMaskRCNN, rgb: np.ndarray, depth: np.ndarray | None = None, *,
                      score_threshold: float = 0.0, class_thresholds: Mapping[int, float] | None = None,
                      precision: str = "fp32", find: Sequence[int] = ()) -> Perceived:
    """Run ``model`` on one ``(H, W, 3) uint8`` RGB image (and the ``(H, W)`` float depth in metres,
    which an RGB-D model needs) and return a :class:`Perceived`.

    The detections are those of :func:`pilepick.segment.model.predict_image` (same thresholds,
    ``precision`` and ``find``);
    their occlusion status comes from :func:`pilepick.perception.base.perceived_from_masks`.
    """
    from pilepick.segment.model import predict_image  # torch is imported only when used

    pred = predict_image(model, rgb, depth, score_threshold=score_threshold, class_thresholds=class_thresholds,
                         precision=precision, find=find)
    return perceived_from_masks(pred.class_ids, pred.scores, pred.visible, pred.occluded)
