"""Instance occlusion segmentation: Mask R-CNN (softmax / softmax_x2 / relook) and its metric.

* :mod:`pilepick.segment.metrics`: PQ over background / visible / occluded masks, mask AP.
* :mod:`pilepick.segment.config`: :class:`SegmenterConfig` (CPU default and paper presets).
* :mod:`pilepick.segment.model`: :class:`OcclusionMaskRCNN`, :func:`predict_image`.
* :mod:`pilepick.segment.weights`: :func:`save_weights`, :func:`load_weights`.
* :mod:`pilepick.segment.training`: :func:`train_step`, :class:`SGDConfig`.
"""

from __future__ import annotations

import importlib
from typing import Any

from pilepick.segment.config import SegmenterConfig
from pilepick.segment.metrics import (
    EvaluationResult,
    OcclusionInstance,
    OcclusionSegmentationEvaluator,
    SummaryScores,
    evaluate,
    instances_from_records,
)

# The model parts import torch; load them on first use so the metric stays light.
_LAZY = {
    "OcclusionMaskRCNN": "model",
    "build_model": "model",
    "image_to_tensor": "model",
    "ImagePrediction": "model",
    "predict_image": "model",
    "target_from_masks": "model",
    "SGDConfig": "training",
    "make_sgd": "training",
    "train_step": "training",
    "load_weights": "weights",
    "save_weights": "weights",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(f"pilepick.segment.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'pilepick.segment' has no attribute {name!r}")


__all__ = [
    "EvaluationResult",
    "ImagePrediction",
    "OcclusionInstance",
    "OcclusionMaskRCNN",
    "OcclusionSegmentationEvaluator",
    "SGDConfig",
    "SegmenterConfig",
    "SummaryScores",
    "build_model",
    "evaluate",
    "image_to_tensor",
    "instances_from_records",
    "load_weights",
    "make_sgd",
    "predict_image",
    "save_weights",
    "target_from_masks",
    "train_step",
]
