"""Evaluate a segmentation model on a dataset: predict every image, then score with the metric.

The metric itself lives in :mod:`pilepick.segment.metrics`; this module only runs the model.
Predictions with ``score >= score_threshold`` are scored, for PQ and for mask AP alike (a
low threshold helps AP and hurts PQ, whose false positives count; 0.5 is the default here and
in :class:`pilepick.perception.LearnedPerception`).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tqdm import tqdm

from pilepick.data.dataset import PileDataset
from pilepick.errors import InvalidArgumentError
from pilepick.segment.metrics import (
    EvaluationResult,
    OcclusionSegmentationEvaluator,
    Variant,
    instances_from_records,
)
from pilepick.segment.model import OcclusionMaskRCNN, predict_perceived

__all__ = ["DEFAULT_SCORE_THRESHOLD", "evaluate_model"]

DEFAULT_SCORE_THRESHOLD = 0.5


def evaluate_model(model: OcclusionMaskRCNN, dataset: PileDataset, *,
                   score_threshold: float = DEFAULT_SCORE_THRESHOLD, variant: Variant = "paper",
                   indices: Sequence[int] | None = None, group_by: str | None = None,
                   progress: bool = False) -> EvaluationResult:
    """Predict ``dataset``'s images with ``model`` and score them against their annotations.

    Args:
        model: the segmenter (its train/eval mode is restored afterwards).
        dataset: images and ground truth (e.g. a sim dataset's ``test`` split).
        score_threshold: detections scoring below it are dropped, in [0, 1].
        variant: ``"paper"`` (visible-mask matching, SQ over bg/visible/occluded) or
            ``"authors"`` (amodal matching, SQ over visible/occluded).
        indices: the images to evaluate (default: all).
        group_by: an image ``extra`` key to group by (see the metric's groups).
        progress: show a tqdm bar.
    """
    if not 0.0 <= score_threshold <= 1.0:
        raise InvalidArgumentError(f"score_threshold {score_threshold} must be in [0, 1]")
    indices = range(len(dataset)) if indices is None else list(indices)
    evaluator = OcclusionSegmentationEvaluator(variant=variant)
    with torch.no_grad():
        for index in tqdm(indices, desc="eval", unit="img", disable=not progress, leave=False):
            record = dataset.record(index)
            predicted = predict_perceived(model, dataset.rgb(index), score_threshold=score_threshold)
            group = None
            if group_by is not None:
                if group_by not in record.extra:
                    raise InvalidArgumentError(
                        f"image {record.file_name!r} has no extra key {group_by!r} to group by")
                group = str(record.extra[group_by])
            evaluator.add(instances_from_records(record.instances), predicted.instances, group=group)
    return evaluator.compute()
