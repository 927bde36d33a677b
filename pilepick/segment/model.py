"""Mask R-CNN (C4 ResNet) for instance occlusion segmentation: softmax, softmax_x2, relook.

The model follows torchvision's detection API:

* train mode: ``model(images, targets) -> dict of scalar losses``;
* eval mode: ``model(images) -> list of per-image dicts`` with ``boxes (N, 4) float32``
  (xyxy input pixels), ``labels (N,) int64`` (1..K), ``scores (N,) float32``,
  ``visible_masks (N, H, W) bool`` and ``occluded_masks (N, H, W) bool``.

``images`` is a list of ``(3, H, W)`` float tensors in [0, 1] (RGB) or, for ``config.input ==
"rgbd"``, ``(4, H, W)``: RGB in [0, 1] and the depth in metres (:func:`rgbd_to_tensor`; a
missing depth, 0 or non-finite, is set to ``config.depth_mean`` before normalisation).
``targets`` is a list of dicts with ``boxes (N, 4) float`` (amodal boxes, xyxy pixels),
``labels (N,) int64 >= 1``, ``visible_masks (N, H, W) uint8/bool`` and ``occluded_masks (N, H, W)
uint8/bool`` (disjoint per instance). :func:`target_from_masks` builds one from masks,
:func:`pilepick.data.dataset.record_to_target` from an annotation record.

Pieces from torchvision: ``GeneralizedRCNNTransform`` (normalise, resize, batch),
``AnchorGenerator``, ``RegionProposalNetwork`` (with a shorter NMS, :mod:`pilepick.segment.rpn`), ``RoIHeads`` (sampling, box coding, NMS),
``roi_align``; the rest is in :mod:`pilepick.segment.heads` and :mod:`pilepick.segment.masks`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor, nn
from torchvision.models.detection.anchor_utils import AnchorGenerator
from torchvision.models.detection.transform import GeneralizedRCNNTransform, resize_boxes

from pilepick.data.dataset import image_to_tensor, rgbd_to_tensor
from pilepick.core.errors import InvalidArgumentError
from pilepick.segment.backbone import build_resnet_parts
from pilepick.segment.config import SegmenterConfig
from pilepick.segment.heads import OcclusionRoIHeads, returned_detections
from pilepick.segment.masks import OCCLUDED, VISIBLE, label_maps, paste_mask_labels
from pilepick.segment.precision import autocast
from pilepick.segment.rpn import ProposalNetwork, RPNHiddenHead

__all__ = [
    "ImagePrediction",
    "OcclusionMaskRCNN",
    "build_model",
    "input_tensor",
    "predict_image",
    "prepare_images",
    "target_from_masks",
]


class OcclusionMaskRCNN(nn.Module):
    """Mask R-CNN C4 with bg / visible / occluded softmax masks (see the module docstring).

    Attributes:
        config: the :class:`SegmenterConfig` it was built from.
        transform, backbone (C4 trunk), rpn, roi_heads (with ``res5`` shared by the box,
        mask and relook branches).
    """

    def __init__(self, config: SegmenterConfig) -> None:
        super().__init__()
        if not isinstance(config, SegmenterConfig):
            raise InvalidArgumentError(f"config must be a SegmenterConfig, got {type(config).__name__}")
        self.config = config
        parts = build_resnet_parts(config.backbone, config.base_width, config.norm, config.input_channels,
                                   config.res5_channels)
        self.transform = GeneralizedRCNNTransform(
            config.min_size, config.max_size, list(config.channel_mean), list(config.channel_std),
            size_divisible=32,
        )
        self.backbone = parts.trunk
        anchors = AnchorGenerator(sizes=(config.anchor_sizes,), aspect_ratios=(config.aspect_ratios,))
        self.rpn = ProposalNetwork(
            anchors,
            RPNHiddenHead(parts.c4_channels, config.rpn_hidden_channels,
                          anchors.num_anchors_per_location()[0]),
            fg_iou_thresh=config.rpn_fg_iou,
            bg_iou_thresh=config.rpn_bg_iou,
            batch_size_per_image=config.rpn_batch_per_image,
            positive_fraction=config.rpn_positive_fraction,
            pre_nms_top_n={"training": config.rpn_pre_nms_train, "testing": config.rpn_pre_nms_test},
            post_nms_top_n={"training": config.rpn_post_nms_train, "testing": config.rpn_post_nms_test},
            nms_thresh=config.rpn_nms_thresh,
        )
        self.roi_heads = OcclusionRoIHeads(config, parts.c4_channels, parts.res5, parts.res5_channels)

    def forward(self, images: list[Tensor], targets: list[dict[str, Tensor]] | None = None, *,
                find: Sequence[Sequence[int]] | None = None, min_scores: Sequence[Tensor] | None = None,
                ) -> dict[str, Tensor] | list[dict[str, Tensor]]:
        """Losses (train mode, ``targets`` required) or detections (eval mode).

        ``find`` (eval mode): per image, class ids in 1..K that get a detection however low
        their best score: the RoI scoring highest for the class when no detection of it passed
        ``config.score_thresh`` and NMS (a target search; see :mod:`pilepick.segment.heads`).

        ``min_scores`` (eval mode): per image a ``(K + 1,)`` float tensor, entry c the lowest
        score a class-c detection is returned with (entry 0 unused); the most confident detection
        of each ``find`` class is returned whatever its score. The others still shape the relook
        density map, so the returned masks are those of a call without it; they only skip the
        relook pass and the pasting (faster when a caller drops them anyway).
        """
        images = prepare_images(images, self.config)
        found = None if find is None else _check_find(find, len(images), self.config.num_classes)
        floors = None if min_scores is None else _check_min_scores(min_scores, len(images), self.config.num_classes)
        if self.training:
            if targets is None:
                raise InvalidArgumentError("targets are required in train mode; call model.eval() to predict")
            if len(targets) != len(images):
                raise InvalidArgumentError(f"got {len(images)} images but {len(targets)} targets")
            internal = [_internal_target(k, t, img, self.config.num_classes)
                        for k, (t, img) in enumerate(zip(targets, images))]
        else:
            internal = None
        original_sizes = [(int(img.shape[1]), int(img.shape[2])) for img in images]
        batch, internal = self.transform(images, internal)
        features = self.backbone(batch.tensors)
        proposals, rpn_losses = self.rpn(batch, {"0": features}, internal)
        detections, head_losses = self.roi_heads(features, proposals, batch.image_sizes, internal,
                                                 *((None, None) if self.training else (found, floors)))
        if self.training:
            return {**rpn_losses, **head_losses}
        return [_finish(d, size, original, self.config.occluded_logit_bias)
                for d, size, original in zip(detections, batch.image_sizes, original_sizes)]


def _finish(det: dict[str, Tensor], size: tuple[int, int], original: tuple[int, int],
            occluded_bias: float) -> dict[str, Tensor]:
    """Boxes back to the caller's pixels; mask logits pasted and argmaxed at that size (the
    occluded logit shifted by ``occluded_bias``)."""
    boxes = resize_boxes(det["boxes"], list(size), list(original))
    labels = paste_mask_labels(det["mask_logits"], boxes, original, occluded_bias)
    return {
        "boxes": boxes,
        "labels": det["labels"],
        "scores": det["scores"],
        "visible_masks": labels == VISIBLE,
        "occluded_masks": labels == OCCLUDED,
    }


def build_model(config: SegmenterConfig, seed: int | None = None) -> OcclusionMaskRCNN:
    """Build a randomly initialised model; with ``seed`` the weights depend on it alone
    (the global torch RNG is left as it was)."""
    if seed is None:
        return OcclusionMaskRCNN(config)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return OcclusionMaskRCNN(config)


# --- inputs ----------------------------------------------------------------------------------


_CHANNELS = {"rgb": "RGB", "rgbd": "RGB + depth in metres"}


def prepare_images(images: list[Tensor], config: SegmenterConfig) -> list[Tensor]:
    """Check ``images`` against ``config.input`` and, for RGB-D, set every missing depth (0 or
    non-finite) to ``config.depth_mean``; the list the model's transform normalises."""
    _check_images(images, config)
    if config.input != "rgbd":
        return list(images)
    return [_fill_missing_depth(img, config.depth_mean) for img in images]


def _check_images(images: list[Tensor], config: SegmenterConfig) -> None:
    c = config.input_channels
    if not isinstance(images, (list, tuple)) or not images:
        raise InvalidArgumentError(
            f"images must be a non-empty list of ({c}, H, W) tensors, got {type(images).__name__}")
    for k, img in enumerate(images):
        if not isinstance(img, Tensor) or img.ndim != 3 or img.shape[0] != c:
            shape = tuple(img.shape) if isinstance(img, Tensor) else type(img).__name__
            raise InvalidArgumentError(
                f"images[{k}] must be a ({c}, H, W) tensor ({_CHANNELS[config.input]}) for the model's input "
                f"{config.input!r}, got {shape}")
        if not img.is_floating_point():
            raise InvalidArgumentError(f"images[{k}] must be float in [0, 1], got dtype {img.dtype}")


def _fill_missing_depth(image: Tensor, mean: float) -> Tensor:
    """``(4, H, W)`` with depth channel values <= 0 or non-finite replaced by ``mean`` (metres)."""
    depth = image[3]
    missing = ~torch.isfinite(depth) | (depth <= 0)
    return torch.cat([image[:3], torch.where(missing, torch.full_like(depth, mean), depth)[None]])


def _check_find(find: Sequence[Sequence[int]], num_images: int, num_classes: int) -> list[list[int]]:
    """``find`` as lists of ints, after checking there is one per image and each is a class id."""
    if isinstance(find, (str, bytes)) or len(find) != num_images:
        raise InvalidArgumentError(f"find must hold one sequence of class ids per image ({num_images}), got {find!r}")
    out = []
    for ids in find:
        ids = [int(c) for c in ids]
        bad = [c for c in ids if not 1 <= c <= num_classes]
        if bad:
            raise InvalidArgumentError(f"find asks for class ids {bad}; the model's are 1..{num_classes}")
        out.append(ids)
    return out


def _check_min_scores(min_scores: Sequence[Tensor], num_images: int, num_classes: int) -> list[Tensor]:
    """``min_scores`` as a list of float tensors, after checking there is one ``(K + 1,)`` per image."""
    if isinstance(min_scores, Tensor) or len(min_scores) != num_images:
        raise InvalidArgumentError(
            f"min_scores must hold one ({num_classes + 1},) tensor per image ({num_images}), got {type(min_scores).__name__}"
            f" of length {len(min_scores)}")
    for k, floor in enumerate(min_scores):
        if not isinstance(floor, Tensor) or floor.shape != (num_classes + 1,) or not floor.is_floating_point():
            shape = tuple(floor.shape) if isinstance(floor, Tensor) else type(floor).__name__
            raise InvalidArgumentError(
                f"min_scores[{k}] must be a ({num_classes + 1},) float tensor (a score per class id 0..{num_classes}), "
                f"got {shape}")
    return list(min_scores)


def _internal_target(k: int, target: dict[str, Tensor], image: Tensor, num_classes: int
                     ) -> dict[str, Tensor]:
    """Validate a target; return ``boxes``, ``labels`` and ``masks`` (label maps 0/1/2)."""
    missing = {"boxes", "labels", "visible_masks", "occluded_masks"} - set(target)
    if missing:
        raise InvalidArgumentError(f"targets[{k}] lacks {sorted(missing)}")
    boxes, labels = target["boxes"], target["labels"]
    vis, occ = target["visible_masks"], target["occluded_masks"]
    n, (height, width) = len(labels), image.shape[1:]
    if boxes.shape != (n, 4) or not boxes.is_floating_point():
        raise InvalidArgumentError(
            f"targets[{k}]['boxes'] must be ({n}, 4) float, got {tuple(boxes.shape)} {boxes.dtype}")
    if labels.dtype != torch.int64 or labels.ndim != 1:
        raise InvalidArgumentError(f"targets[{k}]['labels'] must be (N,) int64, got {labels.dtype}")
    if n and (int(labels.min()) < 1 or int(labels.max()) > num_classes):
        raise InvalidArgumentError(
            f"targets[{k}]['labels'] must be in 1..{num_classes}, got {labels.tolist()}")
    for name, m in (("visible_masks", vis), ("occluded_masks", occ)):
        if m.shape != (n, height, width):
            raise InvalidArgumentError(
                f"targets[{k}]['{name}'] must be ({n}, {height}, {width}), got {tuple(m.shape)}")
    return {"boxes": boxes, "labels": labels, "masks": label_maps(vis, occ)}


def target_from_masks(class_ids: np.ndarray | Tensor, visible: np.ndarray | Tensor,
                      occluded: np.ndarray | Tensor) -> dict[str, Tensor]:
    """Training target from ``(N,)`` class ids and ``(N, H, W)`` visible / occluded masks.

    Boxes are the amodal (visible | occluded) bounding boxes, xyxy with exclusive max
    (a single pixel at (x, y) gives ``[x, y, x + 1, y + 1]``). Instances with an empty
    amodal mask are dropped.
    """
    vis = torch.as_tensor(np.asarray(visible, dtype=bool))
    occ = torch.as_tensor(np.asarray(occluded, dtype=bool))
    labels = torch.as_tensor(np.asarray(class_ids, dtype=np.int64)).reshape(-1)
    if vis.ndim != 3 or vis.shape != occ.shape or len(labels) != vis.shape[0]:
        raise InvalidArgumentError(
            f"need (N,) class ids and (N, H, W) masks, got {tuple(labels.shape)}, "
            f"{tuple(vis.shape)} and {tuple(occ.shape)}")
    amodal = vis | occ
    keep = amodal.flatten(1).any(dim=1)
    amodal, vis, occ, labels = amodal[keep], vis[keep], occ[keep], labels[keep]
    rows, cols = amodal.any(dim=2), amodal.any(dim=1)
    boxes = torch.stack([_first(cols), _first(rows), _last(cols) + 1, _last(rows) + 1], dim=1)
    return {"boxes": boxes.float(), "labels": labels,
            "visible_masks": vis.to(torch.uint8), "occluded_masks": occ.to(torch.uint8)}


def _first(flags: Tensor) -> Tensor:
    return flags.float().argmax(dim=1)


def _last(flags: Tensor) -> Tensor:
    return flags.shape[1] - 1 - flags.flip(1).float().argmax(dim=1)


# --- prediction ------------------------------------------------------------------------------


@dataclass(frozen=True)
class ImagePrediction:
    """The kept detections of one image, as numpy arrays (N detections, image H x W pixels).

    Attributes:
        class_ids: ``(N,) int64`` class ids (the model's labels, 1..K).
        scores: ``(N,) float64`` detection scores in [0, 1].
        visible: ``(N, H, W) bool`` visible masks.
        occluded: ``(N, H, W) bool`` occluded masks (disjoint from each instance's visible mask).
    """

    class_ids: np.ndarray
    scores: np.ndarray
    visible: np.ndarray
    occluded: np.ndarray


def input_tensor(config: SegmenterConfig, rgb: np.ndarray, depth: np.ndarray | None = None) -> Tensor:
    """The model input of one image: ``(3, H, W)`` from the ``(H, W, 3) uint8`` RGB or, for
    ``config.input == "rgbd"``, ``(4, H, W)`` with the ``(H, W) float`` depth in metres, which
    such a model needs (InvalidArgumentError without it). An RGB model ignores ``depth``."""
    if config.input != "rgbd":
        return image_to_tensor(rgb)
    if depth is None:
        raise InvalidArgumentError(
            "this model takes RGB-D input (config.input 'rgbd'): pass the depth too, an (H, W) float array "
            "in metres (camera-frame z)")
    return rgbd_to_tensor(rgb, depth)


@torch.no_grad()
def predict_image(model: OcclusionMaskRCNN, rgb: np.ndarray, depth: np.ndarray | None = None, *,
                  score_threshold: float = 0.0, class_thresholds: Mapping[int, float] | None = None,
                  precision: str = "fp32", find: Sequence[int] = ()) -> ImagePrediction:
    """Run ``model`` on one ``(H, W, 3) uint8`` RGB image and return its kept detections.

    ``depth``: ``(H, W) float`` metres (camera-frame z), required by an RGB-D model
    (``config.input == "rgbd"``) and ignored by an RGB one (see :func:`input_tensor`).

    Detections with ``score >= score_threshold`` are kept, or, for a class id in
    ``class_thresholds``, with a score of at least its own threshold (the model already drops
    those <= ``config.score_thresh``). For each class id in ``find``, its most confident
    detection is kept whatever its score, and the model adds the best RoI of a class it would
    otherwise not detect (``OcclusionMaskRCNN.forward``'s ``find``). The model's label is the
    class id. ``precision``: ``"fp32"``
    (default) or ``"bf16"`` autocast (:mod:`pilepick.segment.precision`). The model's train/eval
    mode is restored afterwards. :func:`pilepick.perception.learned.predict_perceived` turns the
    result into a ``Perceived`` (instances and their occlusion status).
    """
    if find and not isinstance(model, OcclusionMaskRCNN):
        raise InvalidArgumentError(f"find needs a relook / OcclusionMaskRCNN model, got {type(model).__name__}")
    image = input_tensor(model.config, rgb, depth)
    was_training = model.training
    model.eval()
    floors = _score_floors(model.config.num_classes, score_threshold, class_thresholds)
    extra: dict[str, list] = {"find": [list(find)]} if find else {}
    if isinstance(model, OcclusionMaskRCNN):  # it skips the relook pass of what is dropped below
        extra["min_scores"] = [floors]
    try:
        with autocast(precision, image.device.type):
            (det,) = model([image], **extra)
    finally:
        model.train(was_training)
    keep = returned_detections(det["scores"], det["labels"], floors, tuple(find))
    return ImagePrediction(
        class_ids=det["labels"][keep].numpy(),
        scores=det["scores"][keep].numpy().astype(np.float64),
        visible=det["visible_masks"][keep].numpy(),
        occluded=det["occluded_masks"][keep].numpy(),
    )


def _score_floors(num_classes: int, score_threshold: float, class_thresholds: Mapping[int, float] | None
                  ) -> Tensor:
    """``(K + 1,)`` float32: ``score_threshold`` for each class id, or its own from
    ``class_thresholds`` (ids outside 1..K match no detection and are left out)."""
    floors = torch.full((num_classes + 1,), float(score_threshold))
    for class_id, threshold in (class_thresholds or {}).items():
        if 1 <= int(class_id) <= num_classes:
            floors[int(class_id)] = float(threshold)
    return floors
