"""Evaluate a segmentation model on a dataset: predict every image, then score with the metric.

The metric itself lives in :mod:`pilepick.segment.metrics`; this module runs the model and picks
the operating point:

* **Mask AP** is threshold-free: it is computed on every detection the model returns (score
  above ``config.score_thresh``, 0.05 as in the authors' code).
* **PQ** counts every kept detection as a true or a false positive, so it depends on a score
  threshold: detections with ``score >= score_threshold`` are scored. Training chooses that
  threshold on the validation images (the one of :data:`THRESHOLD_GRID` with the best mPQ) and
  stores it with the weights; ``pilepick eval`` and :class:`pilepick.perception.LearnedPerception`
  use the stored one by default (:data:`DEFAULT_SCORE_THRESHOLD` for weights without one).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import torch
from tqdm import tqdm

from pilepick.data.dataset import PileDataset
from pilepick.core.errors import InvalidArgumentError
from pilepick.core.instance import Instance
from pilepick.segment.matching import Background, Variant
from pilepick.segment.metrics import OcclusionSegmentationEvaluator, instances_from_records
from pilepick.segment.scores import EvaluationResult, SummaryScores
from pilepick.segment.model import OcclusionMaskRCNN
from pilepick.segment.precision import autocast
from pilepick.core.checks import check_threshold

__all__ = [
    "DEFAULT_SCORE_THRESHOLD",
    "THRESHOLD_GRID",
    "ImagePredictions",
    "choose_score_threshold",
    "evaluate_model",
    "predict_dataset",
    "score_predictions",
    "stored_score_threshold",
]

#: PQ threshold for weights that do not store one.
DEFAULT_SCORE_THRESHOLD = 0.5
#: Thresholds tried on the validation images.
THRESHOLD_GRID = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)


@dataclass(frozen=True)
class ImagePredictions:
    """One image's ground truth and every detection of the model (score order)."""

    gt: list[Instance]
    pred: list[Instance]


def predict_dataset(model: OcclusionMaskRCNN, dataset: PileDataset, indices: Sequence[int] | None = None,
                    progress: bool = False, precision: str = "fp32") -> list[ImagePredictions]:
    """Run ``model`` on ``dataset``'s images (default all) at ``precision`` (``"fp32"`` or ``"bf16"``
    autocast); the model's mode is restored. An RGB-D model (``config.input == "rgbd"``) gets each
    image's depth (AssetFileError for a dataset without)."""
    indices = range(len(dataset)) if indices is None else list(indices)
    with_depth = model.config.input == "rgbd"
    was_training = model.training
    model.eval()
    device = next(model.parameters()).device
    out: list[ImagePredictions] = []
    try:
        with torch.no_grad(), autocast(precision, device.type):
            for index in tqdm(indices, desc="predict", unit="img", disable=not progress, leave=False):
                (det,) = model([dataset.image(index, with_depth).to(device)])
                det = {k: v.cpu() for k, v in det.items()}
                pred = [Instance(int(c), v.numpy(), o.numpy(), float(s)) for c, v, o, s in zip(
                    det["labels"], det["visible_masks"], det["occluded_masks"], det["scores"])]
                out.append(ImagePredictions(instances_from_records(dataset.record(index).instances), pred))
    finally:
        model.train(was_training)
    return out


def score_predictions(images: Sequence[ImagePredictions], score_threshold: float, *,
                      variant: Variant = "paper", compute_ap: bool = True,
                      background: Background = "union_box") -> EvaluationResult:
    """PQ of the detections with ``score >= score_threshold``; mask AP of all of them."""
    check_threshold("score_threshold", score_threshold)
    pq = OcclusionSegmentationEvaluator(variant=variant, compute_ap=False, background=background)
    ap = OcclusionSegmentationEvaluator(variant=variant, compute_ap=True) if compute_ap else None
    for image in images:
        pq.add(image.gt, [p for p in image.pred if p.score >= score_threshold])
        if ap is not None:
            ap.add(image.gt, image.pred)
    overall = pq.compute().overall
    if ap is not None:
        overall = _with_ap(overall, ap.compute().overall)
    return EvaluationResult(overall=overall)


def _with_ap(pq: SummaryScores, ap: SummaryScores) -> SummaryScores:
    by_class = {c.class_id: c.ap for c in ap.classes}
    classes = tuple(replace(c, ap=by_class.get(c.class_id)) for c in pq.classes)
    return replace(pq, classes=classes, map=ap.map, ap50=ap.ap50, voc_ap50_amodal=ap.voc_ap50_amodal)


def choose_score_threshold(images: Sequence[ImagePredictions], grid: Sequence[float] = THRESHOLD_GRID, *,
                           variant: Variant = "paper") -> tuple[float, float]:
    """The threshold of ``grid`` with the highest mPQ on ``images`` (ties: the higher one),
    and that mPQ."""
    if not grid:
        raise InvalidArgumentError("the threshold grid is empty")
    scored = [(score_predictions(images, t, variant=variant, compute_ap=False).overall.mpq, t) for t in grid]
    mpq, threshold = max(scored)
    return threshold, mpq


def stored_score_threshold(metadata: dict[str, Any]) -> float:
    """The PQ threshold stored with weights (their ``metadata``), else the default."""
    value = metadata.get("score_threshold")
    return DEFAULT_SCORE_THRESHOLD if value is None else float(value)


def evaluate_model(model: OcclusionMaskRCNN, dataset: PileDataset, *,
                   score_threshold: float = DEFAULT_SCORE_THRESHOLD, variant: Variant = "paper",
                   indices: Sequence[int] | None = None, progress: bool = False,
                   background: Background = "union_box", precision: str = "fp32") -> EvaluationResult:
    """Predict ``dataset``'s images with ``model`` and score them (see the module docstring).

    Args:
        model: the segmenter (its train/eval mode is restored afterwards).
        dataset: images and ground truth (e.g. a sim dataset's ``test`` split).
        score_threshold: PQ counts detections with at least this score, in [0, 1].
        variant: ``"paper"`` (visible-mask matching, SQ over bg/visible/occluded) or
            ``"authors"`` (amodal matching, SQ over visible/occluded).
        indices: the images to evaluate (default: all).
        progress: show a tqdm bar.
        background: the paper variant's background region, ``"union_box"`` (default) or
            ``"own_boxes"`` (see :mod:`pilepick.segment.metrics`).
        precision: the forward pass's, ``"fp32"`` (default) or ``"bf16"`` autocast.
    """
    check_threshold("score_threshold", score_threshold)
    return score_predictions(predict_dataset(model, dataset, indices, progress, precision), score_threshold,
                             variant=variant, background=background)

