"""The region proposal network of the C4 Mask R-CNN: torchvision's RPN with a configurable head
width and an NMS that stops once it has the proposals it keeps.

torchvision's :class:`~torchvision.models.detection.rpn.RegionProposalNetwork` runs NMS over all
``pre_nms_top_n`` boxes (CPU preset in training: 2,000 an image) and then keeps the first
``post_nms_top_n`` (500). Greedy NMS visits boxes in score order, and whether a box is kept
depends only on the boxes before it, so NMS over the highest-scoring prefix of the boxes keeps
exactly the full run's kept boxes that lie in that prefix, in the same order.
:func:`top_nms` runs NMS on a prefix twice as long as the number it needs, and on a longer one
only when that prefix keeps too few: the result is the full NMS's first ``max_keep`` indices,
at a fraction of its quadratic cost (measured in ``benchmarks/segment.py``).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torchvision.models.detection.rpn import RegionProposalNetwork
from torchvision.ops import boxes as box_ops

from pilepick.core.errors import InvalidArgumentError

__all__ = ["ProposalNetwork", "RPNHiddenHead", "top_nms"]


class RPNHiddenHead(nn.Module):
    """RPN head with a configurable hidden width (paper: 512): 3x3 conv + ReLU, then 1x1
    objectness ``(B, A, h, w)`` and box deltas ``(B, 4A, h, w)`` per feature level."""

    def __init__(self, in_channels: int, hidden_channels: int, num_anchors: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(in_channels, hidden_channels, 3, padding=1)
        self.cls_logits = nn.Conv2d(hidden_channels, num_anchors, 1)
        self.bbox_pred = nn.Conv2d(hidden_channels, 4 * num_anchors, 1)
        for layer in (self.conv, self.cls_logits, self.bbox_pred):
            nn.init.normal_(layer.weight, std=0.01)
            nn.init.zeros_(layer.bias)

    def forward(self, features: list[Tensor]) -> tuple[list[Tensor], list[Tensor]]:
        """Per level: objectness and box deltas in float32, also under bf16 autocast, so that
        proposals are decoded from float32 anchors (bf16 would round box corners to 2 px at
        x >= 256) and objectness scores do not tie by the hundred."""
        hidden = [torch.relu(self.conv(f)) for f in features]
        return [self.cls_logits(h).float() for h in hidden], [self.bbox_pred(h).float() for h in hidden]


def top_nms(boxes: Tensor, scores: Tensor, iou_threshold: float, max_keep: int) -> Tensor:
    """``torchvision.ops.nms(boxes, scores, iou_threshold)[:max_keep]``, computed on as short a
    prefix of the boxes in score order as gives ``max_keep`` kept boxes.

    Args:
        boxes: ``(N, 4)`` xyxy boxes.
        scores: ``(N,)`` scores; ties are visited in input order, as torchvision's stable sort does.
        iou_threshold: boxes overlapping a kept one by IoU > this are dropped.
        max_keep: how many kept boxes are wanted (>= 1).

    Returns:
        ``(min(max_keep, K),) int64`` indices into ``boxes``, by decreasing score, where K is the
        number of boxes the full NMS keeps.
    """
    if isinstance(max_keep, bool) or not isinstance(max_keep, int) or max_keep < 1:
        raise InvalidArgumentError(f"max_keep must be an int >= 1, got {max_keep!r}")
    order = scores.sort(stable=True, descending=True).indices
    prefix = 2 * max_keep
    while True:
        head = order[:prefix]
        # float32, as torchvision's autocast wrapper of nms casts (its CPU kernel has no bf16)
        kept = head[box_ops.nms(boxes[head].float(), scores[head].float(), iou_threshold)]
        if len(kept) >= max_keep or prefix >= len(order):
            return kept[:max_keep]
        prefix *= 2


class ProposalNetwork(RegionProposalNetwork):
    """torchvision's RPN on one feature level, with :func:`top_nms` in place of the full NMS.

    Proposals are the same as torchvision's ``filter_proposals`` gives for one level: per image the
    ``pre_nms_top_n`` highest objectness scores, boxes clipped to the image, boxes smaller than
    ``min_size`` and scores below ``score_thresh`` dropped, NMS at ``nms_thresh``, the first
    ``post_nms_top_n`` kept. Takes the arguments of ``RegionProposalNetwork``.
    """

    def filter_proposals(self, proposals: Tensor, objectness: Tensor, image_shapes: list[tuple[int, int]],
                         num_anchors_per_level: list[int]) -> tuple[list[Tensor], list[Tensor]]:
        """``(B, A, 4)`` decoded boxes and ``(B * A, 1)`` objectness logits -> per image the kept
        ``(P_i, 4)`` boxes and their ``(P_i,)`` objectness probabilities."""
        if len(num_anchors_per_level) != 1:
            raise InvalidArgumentError(
                f"ProposalNetwork takes one feature level, got {len(num_anchors_per_level)}")
        num_images = proposals.shape[0]
        logits = objectness.detach().reshape(num_images, -1)
        top = logits.topk(min(self.pre_nms_top_n(), logits.shape[1]), dim=1).indices
        rows = torch.arange(num_images, device=proposals.device)[:, None]
        probabilities = torch.sigmoid(logits[rows, top])
        final_boxes, final_scores = [], []
        for boxes, scores, shape in zip(proposals[rows, top], probabilities, image_shapes):
            boxes = box_ops.clip_boxes_to_image(boxes, shape)
            keep = box_ops.remove_small_boxes(boxes, self.min_size)
            keep = keep[scores[keep] >= self.score_thresh]
            boxes, scores = boxes[keep], scores[keep]
            if len(scores):
                keep = top_nms(boxes, scores, self.nms_thresh, self.post_nms_top_n())
                boxes, scores = boxes[keep], scores[keep]
            final_boxes.append(boxes)
            final_scores.append(scores)
        return final_boxes, final_scores
