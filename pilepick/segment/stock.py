"""The peer: torchvision's stock Mask R-CNN on the same C4 trunk, with binary visible masks.

An occlusion-blind baseline for the relook model (``pilepick train --model maskrcnn``). It is
``torchvision.models.detection.MaskRCNN`` with its own RoI heads — the two-layer MLP box head
(1024 wide) on 7 x 7 RoIAlign features and the four-conv mask head (``mask_channels`` wide,
torchvision's 256 by default) with a class-specific 28 x 28 sigmoid mask — on the same trunk (conv1 .. res4 of :func:`build_resnet_parts`, from
scratch, the config's width and norm), the same transform, anchors and RPN settings, RoI
sampling and inference thresholds as :class:`~pilepick.segment.model.OcclusionMaskRCNN`.

* **Training target**: the visible masks only (a binary mask per instance; the occluded masks
  are ignored), boxes = each visible mask's bounding box (xyxy, exclusive max); instances with
  no visible pixel are dropped.
* **Output** (eval mode): the same per-image dicts as ``OcclusionMaskRCNN``: ``boxes``,
  ``labels``, ``scores``, ``visible_masks (N, H, W) bool`` (sigmoid >= 0.5) and
  ``occluded_masks`` all False. So the evaluation, ``LearnedPerception`` and the bench use it
  unchanged, and as a perception it has no occlusion edges at all.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torchvision.models.detection import MaskRCNN
from torchvision.models.detection.anchor_utils import AnchorGenerator
from torchvision.models.detection.faster_rcnn import FastRCNNPredictor
from torchvision.models.detection.mask_rcnn import MaskRCNNHeads, MaskRCNNPredictor
from torchvision.ops import MultiScaleRoIAlign

from pilepick.core.errors import InvalidArgumentError
from pilepick.segment.backbone import build_resnet_parts
from pilepick.segment.config import SegmenterConfig
from pilepick.segment.model import prepare_images
from pilepick.segment.rpn import RPNHiddenHead

__all__ = ["STOCK_VARIANT", "StockMaskRCNN", "stock_target"]

#: The ``SegmenterConfig.variant`` of the stock model.
STOCK_VARIANT = "maskrcnn"
#: Width of torchvision's two-layer MLP box head (its default representation size).
BOX_HEAD_WIDTH = 1024


class StockMaskRCNN(nn.Module):
    """torchvision's Mask R-CNN on the C4 trunk (see the module docstring).

    Attributes:
        config: the :class:`SegmenterConfig` (``variant == "maskrcnn"``) it was built from.
        net: the ``torchvision.models.detection.MaskRCNN``.
    """

    def __init__(self, config: SegmenterConfig) -> None:
        super().__init__()
        if not isinstance(config, SegmenterConfig) or config.variant != STOCK_VARIANT:
            raise InvalidArgumentError(f"StockMaskRCNN needs a SegmenterConfig with variant {STOCK_VARIANT!r}, "
                                       f"got {getattr(config, 'variant', type(config).__name__)!r}")
        self.config = config
        parts = build_resnet_parts(config.backbone, config.base_width, config.norm, config.input_channels)
        trunk = parts.trunk
        trunk.out_channels = parts.c4_channels  # what torchvision's heads read
        anchors = AnchorGenerator(sizes=(config.anchor_sizes,), aspect_ratios=(config.aspect_ratios,))
        self.net = MaskRCNN(
            trunk, num_classes=None,  # given by the two predictors below
            min_size=config.min_size, max_size=config.max_size,
            image_mean=list(config.channel_mean), image_std=list(config.channel_std),
            rpn_anchor_generator=anchors,
            rpn_head=RPNHiddenHead(parts.c4_channels, config.rpn_hidden_channels,
                                   anchors.num_anchors_per_location()[0]),
            rpn_pre_nms_top_n_train=config.rpn_pre_nms_train, rpn_pre_nms_top_n_test=config.rpn_pre_nms_test,
            rpn_post_nms_top_n_train=config.rpn_post_nms_train, rpn_post_nms_top_n_test=config.rpn_post_nms_test,
            rpn_nms_thresh=config.rpn_nms_thresh, rpn_fg_iou_thresh=config.rpn_fg_iou,
            rpn_bg_iou_thresh=config.rpn_bg_iou, rpn_batch_size_per_image=config.rpn_batch_per_image,
            rpn_positive_fraction=config.rpn_positive_fraction,
            box_roi_pool=MultiScaleRoIAlign(["0"], config.roi_size, config.roi_sampling_ratio),
            mask_roi_pool=MultiScaleRoIAlign(["0"], 2 * config.roi_size, config.roi_sampling_ratio),
            mask_head=MaskRCNNHeads(parts.c4_channels, (config.mask_channels,) * 4, 1),
            mask_predictor=MaskRCNNPredictor(config.mask_channels, config.mask_channels, config.num_classes + 1),
            box_predictor=FastRCNNPredictor(BOX_HEAD_WIDTH, config.num_classes + 1),
            box_score_thresh=config.score_thresh, box_nms_thresh=config.nms_thresh,
            box_detections_per_img=config.detections_per_img,
            box_fg_iou_thresh=config.roi_fg_iou, box_bg_iou_thresh=config.roi_bg_iou,
            box_batch_size_per_image=config.rois_per_image, box_positive_fraction=config.roi_positive_fraction,
        )

    def forward(self, images: list[Tensor], targets: list[dict[str, Tensor]] | None = None
                ) -> dict[str, Tensor] | list[dict[str, Tensor]]:
        """Losses (train mode, ``targets`` required) or detections (eval mode), as
        :class:`~pilepick.segment.model.OcclusionMaskRCNN`."""
        images = prepare_images(images, self.config)  # checked against config.input; missing depth filled
        if self.training:
            if targets is None:
                raise InvalidArgumentError("targets are required in train mode; call model.eval() to predict")
            if len(targets) != len(images):
                raise InvalidArgumentError(f"got {len(images)} images but {len(targets)} targets")
            return self.net(list(images), [stock_target(t) for t in targets])
        return [_finish(d) for d in self.net(list(images))]


def stock_target(target: dict[str, Tensor]) -> dict[str, Tensor]:
    """Our training target (``labels``, ``visible_masks (N, H, W)``, ...) as torchvision's:
    ``boxes`` of the visible masks (xyxy, exclusive max), ``labels``, ``masks (N, H, W) uint8``;
    instances without a visible pixel dropped."""
    visible = target["visible_masks"].bool()
    keep = visible.flatten(1).any(1) if visible.numel() else torch.zeros(len(visible), dtype=torch.bool)
    visible = visible[keep]
    rows, cols = visible.any(2), visible.any(1)
    boxes = torch.stack([_first(cols), _first(rows), _last(cols) + 1, _last(rows) + 1], dim=1).float()
    return {"boxes": boxes.reshape(-1, 4), "labels": target["labels"][keep].long(), "masks": visible.to(torch.uint8)}


def _first(flags: Tensor) -> Tensor:
    return flags.float().argmax(1)


def _last(flags: Tensor) -> Tensor:
    return flags.shape[1] - 1 - flags.flip(1).float().argmax(1)


def _finish(det: dict[str, Tensor]) -> dict[str, Tensor]:
    visible = det["masks"][:, 0] >= 0.5
    return {"boxes": det["boxes"], "labels": det["labels"], "scores": det["scores"],
            "visible_masks": visible, "occluded_masks": torch.zeros_like(visible)}
