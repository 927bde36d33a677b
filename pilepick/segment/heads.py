"""RoI heads of the C4 Mask R-CNN with 3-class softmax masks and the optional relook stage.

Built on torchvision's :class:`~torchvision.models.detection.roi_heads.RoIHeads` (proposal
matching, RoI sampling, box coding, the Fast R-CNN loss, per-class NMS); this module adds
what the paper adds:

* One res5 shared by the box branch and the mask branch (C4 design): RoIAlign 7x7 on the C4
  map -> res5 (stride 1) -> mean pool -> class / box (``FastRCNNPredictor``), and for the
  mask -> 2x2 stride-2 deconv to ``mask_channels`` at 14x14 + ReLU -> 1x1 conv to
  ``num_classes * 3`` (class-specific; bg / visible / occluded). The label's 3 channels are
  used: the GT label in training, the predicted label at test time.
* Loss: softmax cross-entropy over the 3 channels on the positive RoIs (x2 for
  ``softmax_x2``).
* Relook: the stage-1 probabilities (detached) make an instance density map
  (:func:`~pilepick.segment.masks.instance_density_map`), concatenated with the C4 map ->
  3x3 conv to C4 channels + ReLU -> RoIAlign 7x7 on the same RoIs -> the SAME res5 and
  deconv modules -> 1x1 conv to 3 channels (class-agnostic). Fused logits = stage 1 +
  stage 2; loss = CE(stage 1) + CE(stage 1 + stage 2) (authors' code; the paper's text
  puts the loss on the fused result only: ``relook_stage1_loss=False``). In training the
  density map is made from all sampled positive RoIs (no NMS), at test time from the
  detections after NMS, as the paper describes.
* Inference: per-class NMS 0.3, score > 0.05, at most 100 detections (authors' code), then
  the mask branch is run again on the detected boxes (the paper's "more accurate boxes").
* Finding a class (``find``, this project's addition for target search): for each class asked
  for that has no detection after that filter, the RoI scoring highest for it is added as a
  detection, with its score and its class-specific box, however low the score.
* Returning only some detections (``min_scores``, this project's addition for speed): the
  detections under a caller's per-class score floor still make the relook density map, so the
  masks of the others are exactly as without it, but they get no relook pass and are not
  returned (the most confident detection of each ``find`` class is returned whatever its score).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torchvision.models.detection.faster_rcnn import FastRCNNPredictor
from torchvision.models.detection.roi_heads import RoIHeads, fastrcnn_loss
from torchvision.ops import boxes as box_ops

from pilepick.segment.config import FEATURE_STRIDE, SegmenterConfig
from pilepick.segment.masks import NUM_MASK_CLASSES, instance_density_map, mask_targets
from pilepick.segment.roi_pool import roi_align_separable
from pilepick.segment.sampling import instance_weights, sample_rois

__all__ = ["OcclusionRoIHeads", "returned_detections"]


class OcclusionRoIHeads(RoIHeads):
    """Box + 3-class mask heads on the C4 feature map (see the module docstring).

    Args:
        config: the model configuration.
        c4_channels: channels of the C4 feature map.
        res5: the stride-1 res5 module, ``(R, c4_channels, S, S) -> (R, res5_channels, S, S)``.
        res5_channels: its output channels.
    """

    def __init__(self, config: SegmenterConfig, c4_channels: int, res5: nn.Module,
                 res5_channels: int) -> None:
        super().__init__(
            box_roi_pool=None,
            box_head=None,
            box_predictor=FastRCNNPredictor(res5_channels, config.num_classes + 1),
            fg_iou_thresh=config.roi_fg_iou,
            bg_iou_thresh=config.roi_bg_iou,
            batch_size_per_image=config.rois_per_image,
            positive_fraction=config.roi_positive_fraction,
            bbox_reg_weights=None,
            score_thresh=config.score_thresh,
            nms_thresh=config.nms_thresh,
            detections_per_img=config.detections_per_img,
        )
        self.num_classes = config.num_classes
        self.roi_size = config.roi_size
        self.sampling_ratio = config.roi_sampling_ratio
        self.mask_loss_weight = config.mask_loss_weight
        self.stage1_loss = not config.relook or config.relook_stage1_loss
        # None keeps the unweighted mean (bit-identical to runs from before the option existed).
        self.mask_class_weights = None if config.mask_class_weights == (1.0, 1.0, 1.0) else config.mask_class_weights
        self.roi_occlusion_power = config.roi_occlusion_power
        self.res5 = res5
        self.mask_deconv = nn.ConvTranspose2d(res5_channels, config.mask_channels, 2, stride=2)
        self.mask_logits = nn.Conv2d(config.mask_channels, config.num_classes * NUM_MASK_CLASSES, 1)
        hidden: list[nn.Module] = [self.mask_deconv]
        outputs: list[nn.Module] = [self.mask_logits]
        self.relook_conv: nn.Conv2d | None = None
        self.relook_logits: nn.Conv2d | None = None
        if config.relook:
            self.relook_conv = nn.Conv2d(NUM_MASK_CLASSES + c4_channels, c4_channels, 3, padding=1)
            self.relook_logits = nn.Conv2d(config.mask_channels, NUM_MASK_CLASSES, 1)
            hidden.append(self.relook_conv)
            outputs.append(self.relook_logits)
        # Detectron's mask-head init: MSRA fill for hidden layers, std 0.001 for the logits.
        for layer in hidden:
            nn.init.kaiming_normal_(layer.weight, mode="fan_out", nonlinearity="relu")
            nn.init.zeros_(layer.bias)
        for layer in outputs:
            nn.init.normal_(layer.weight, std=0.001)
            nn.init.zeros_(layer.bias)

    @property
    def mask_size(self) -> int:
        """Side M of the predicted masks (2 x ``roi_size``)."""
        return 2 * self.roi_size

    # --- pieces ----------------------------------------------------------------------------

    def roi_features(self, features: Tensor, boxes: list[Tensor]) -> Tensor:
        """RoIAlign ``(B, C, h, w)`` stride-16 features on per-image ``(R_i, 4)`` input-pixel
        boxes -> ``(sum R_i, C, S, S)``, in float32 also under autocast (as torchvision's
        ``roi_align``); :mod:`pilepick.segment.roi_pool` says why it is two matrix products.

        The result is in channels-last memory, so res5 and the mask head run their convolutions
        on the RoIs in NHWC: oneDNN's NCHW kernels are slow on batches of 7x7 maps (on a 2-core
        AVX2 CPU inference went from 433 to 344 ms an image, scores within 2e-6; see the README)."""
        pooled = roi_align_separable(features.float(), boxes, self.roi_size, 1.0 / FEATURE_STRIDE,
                                     self.sampling_ratio)
        return pooled.contiguous(memory_format=torch.channels_last)

    def upsample(self, x: Tensor) -> Tensor:
        """``mask_deconv`` (2x2, stride 2): ``(R, C5, S, S) -> (R, C_m, 2S, 2S)``.

        Computed as a 1x1 convolution to ``4 C_m`` channels and a pixel shuffle: the same
        function, since the deconvolution's 2x2 output blocks do not overlap, but one matrix
        product, whose backward is several times faster on the CPU than a transposed
        convolution's. The parameters stay those of ``mask_deconv``.
        """
        w = self.mask_deconv.weight                                       # (C5, C_m, 2, 2)
        weight = w.permute(1, 2, 3, 0).reshape(w.shape[1] * 4, w.shape[0], 1, 1)
        bias = self.mask_deconv.bias
        return F.pixel_shuffle(F.conv2d(x, weight, None if bias is None else bias.repeat_interleave(4)), 2)

    def box_outputs(self, res5_out: Tensor) -> tuple[Tensor, Tensor]:
        """``(R, C5, S, S)`` -> class logits ``(R, K + 1)`` and box deltas ``(R, 4 (K + 1))``, float32
        also under autocast (boxes are decoded from them)."""
        logits, deltas = self.box_predictor(res5_out.mean(dim=(2, 3)))
        return logits.float(), deltas.float()

    def stage1_logits(self, res5_out: Tensor, labels: Tensor) -> Tensor:
        """``(R, C5, S, S)`` res5 output and ``(R,)`` labels in 1..K -> ``(R, 3, M, M)``
        mask logits of each RoI's label."""
        x = self.mask_logits(F.relu(self.upsample(res5_out)))
        x = x.view(x.shape[0], self.num_classes, NUM_MASK_CLASSES, *x.shape[2:])
        return x[torch.arange(x.shape[0], device=x.device), labels - 1]

    def stage2_logits(self, features: Tensor, boxes: list[Tensor], logits1: Tensor,
                      rois: list[Tensor] | None = None) -> Tensor:
        """Relook: ``(R', 3, M, M)`` class-agnostic logits from the density map of the RoIs'
        stage-1 probabilities (``logits1``, ``(R, 3, M, M)`` for the per-image ``boxes``, detached
        here), for the per-image boxes ``rois`` (default: ``boxes``, R' = R)."""
        assert self.relook_conv is not None and self.relook_logits is not None
        batch_index = torch.cat([
            torch.full((len(b),), i, dtype=torch.int64, device=features.device)
            for i, b in enumerate(boxes)
        ])
        density = instance_density_map(
            F.softmax(logits1.detach(), dim=1), torch.cat(boxes), batch_index,
            (features.shape[0], features.shape[2], features.shape[3]), 1.0 / FEATURE_STRIDE,
        )
        relook = F.relu(self.relook_conv(torch.cat([density, features], dim=1)))
        x = self.res5(self.roi_features(relook, boxes if rois is None else rois))
        return self.relook_logits(F.relu(self.upsample(x)))

    # --- forward ---------------------------------------------------------------------------

    def forward(  # type: ignore[override]
        self,
        features: Tensor,
        proposals: list[Tensor],
        image_shapes: list[tuple[int, int]],
        targets: list[dict[str, Tensor]] | None = None,
        find: list[list[int]] | None = None,
        min_scores: list[Tensor] | None = None,
    ) -> tuple[list[dict[str, Tensor]], dict[str, Tensor]]:
        """Train: losses from sampled proposals. Eval: detections with fused mask logits.

        Args:
            features: ``(B, C4, h, w)`` C4 feature map.
            proposals: per image ``(P_i, 4)`` RPN boxes in input pixels.
            image_shapes: per image ``(H_i, W_i)`` before padding.
            targets: training only: per image ``boxes (N, 4)``, ``labels (N,)`` and
                ``masks (N, H, W) uint8`` label maps (0 / 1 / 2).
            find: eval only: per image, class ids in 1..K that get a detection however low
                their best score (see the module docstring); None: none.
            min_scores: eval only: per image a ``(K + 1,)`` float tensor, entry c the lowest
                score a class-c detection is returned with (entry 0 unused; see the module
                docstring); None: every detection is returned.

        Returns:
            ``(detections, losses)``. In eval, each detection dict holds ``boxes (D, 4)``,
            ``scores (D,)``, ``labels (D,)`` and ``mask_logits (D, 3, M, M)``; in training the
            list is empty and ``losses`` holds ``loss_classifier``, ``loss_box_reg``,
            ``loss_mask`` (stage 1; left out for relook with ``relook_stage1_loss=False``)
            and, for relook, ``loss_mask_relook`` (the fused logits).
        """
        if self.training:
            if targets is None:
                raise ValueError("targets are needed in training mode")
            return [], self._losses(features, proposals, targets)
        return self._detect(features, proposals, image_shapes, find, min_scores), {}

    def _losses(self, features: Tensor, proposals: list[Tensor],
                targets: list[dict[str, Tensor]]) -> dict[str, Tensor]:
        proposals, matched_idxs, labels, regression_targets = self.select_training_samples(
            proposals, targets)
        res5_out = self.res5(self.roi_features(features, proposals))
        class_logits, box_regression = self.box_outputs(res5_out)
        loss_classifier, loss_box_reg = fastrcnn_loss(class_logits, box_regression, labels,
                                                      regression_targets)
        positive = [torch.where(lab > 0)[0] for lab in labels]
        offsets = torch.cumsum(torch.tensor([0] + [len(p) for p in proposals[:-1]]), 0).tolist()
        flat = torch.cat([idx + off for idx, off in zip(positive, offsets)])
        pos_boxes = [p[idx] for p, idx in zip(proposals, positive)]
        pos_labels = torch.cat([lab[idx] for lab, idx in zip(labels, positive)])
        gt = torch.cat([
            mask_targets(t["masks"], b, m[idx], self.mask_size)
            for t, b, m, idx in zip(targets, pos_boxes, matched_idxs, positive)
        ])
        logits1 = self.stage1_logits(res5_out[flat], pos_labels)
        losses = {"loss_classifier": loss_classifier, "loss_box_reg": loss_box_reg}
        if self.stage1_loss:
            losses["loss_mask"] = self.mask_loss_weight * _mask_loss(logits1, gt, self.mask_class_weights)
        if self.relook_conv is not None:
            if flat.numel():
                logits2 = self.stage2_logits(features, pos_boxes, logits1)
                losses["loss_mask_relook"] = _mask_loss(logits1 + logits2, gt, self.mask_class_weights)
            else:  # no GT in the batch: nothing to relook at
                losses["loss_mask_relook"] = _mask_loss(logits1, gt, self.mask_class_weights)
        return losses

    def select_training_samples(  # type: ignore[override]
        self, proposals: list[Tensor], targets: list[dict[str, Tensor]]
    ) -> tuple[list[Tensor], list[Tensor], list[Tensor], list[Tensor]]:
        """torchvision's sampling, or with ``roi_occlusion_power`` set the occlusion-weighted one
        of :mod:`pilepick.segment.sampling`; per image the sampled ``(S_i, 4)`` proposals, their
        matched instance indices and labels ``(S_i,)``, and the box regression targets."""
        if self.roi_occlusion_power is None:
            return super().select_training_samples(proposals, targets)
        gt_boxes = [t["boxes"].to(proposals[0].dtype) for t in targets]
        proposals = self.add_gt_proposals(proposals, gt_boxes)
        matched, labels = self.assign_targets_to_proposals(proposals, gt_boxes, [t["labels"] for t in targets])
        matched_boxes = []
        for i, (target, boxes) in enumerate(zip(targets, gt_boxes)):
            weights = instance_weights(target["masks"], self.roi_occlusion_power)
            keep = sample_rois(labels[i], matched[i], weights, self.fg_bg_sampler.batch_size_per_image,
                               self.fg_bg_sampler.positive_fraction)
            proposals[i], labels[i], matched[i] = proposals[i][keep], labels[i][keep], matched[i][keep]
            matched_boxes.append((boxes if len(boxes) else boxes.new_zeros((1, 4)))[matched[i]])
        return proposals, matched, labels, self.box_coder.encode(matched_boxes, proposals)

    def _detect(self, features: Tensor, proposals: list[Tensor], image_shapes: list[tuple[int, int]],
                find: list[list[int]] | None = None, min_scores: list[Tensor] | None = None
                ) -> list[dict[str, Tensor]]:
        res5_out = self.res5(self.roi_features(features, proposals))
        class_logits, box_regression = self.box_outputs(res5_out)
        boxes, scores, labels = self.postprocess_detections(class_logits, box_regression,
                                                            proposals, image_shapes)
        if find is not None:
            boxes, scores, labels = self.add_found(class_logits, box_regression, proposals, image_shapes,
                                                   find, (boxes, scores, labels))
        returned = None
        if min_scores is not None:
            returned = [returned_detections(s, lab, floor, () if find is None else find[i])
                        for i, (s, lab, floor) in enumerate(zip(scores, labels, min_scores))]
        logits = self.fused_mask_logits(features, boxes, labels, returned)
        if returned is not None:
            boxes, scores, labels = ([x[r] for x, r in zip(part, returned)] for part in (boxes, scores, labels))
        counts = [len(b) for b in boxes]
        return [
            {"boxes": b, "scores": s, "labels": lab, "mask_logits": m}
            for b, s, lab, m in zip(boxes, scores, labels, logits.split(counts))
        ]

    def add_found(self, class_logits: Tensor, box_regression: Tensor, proposals: list[Tensor],
                  image_shapes: list[tuple[int, int]], find: list[list[int]],
                  detections: tuple[list[Tensor], list[Tensor], list[Tensor]],
                  ) -> tuple[list[Tensor], list[Tensor], list[Tensor]]:
        """Per image, the detections ``(boxes (D, 4), scores (D,), labels (D,))`` plus, for
        each class of ``find[i]`` without a detection, the RoI with that class's highest
        softmax score: its box decoded for that class and clipped, its score, its label.

        ``class_logits (sum P_i, K + 1)`` and ``box_regression (sum P_i, 4 (K + 1))`` are the
        box head's outputs for the per-image ``(P_i, 4)`` ``proposals``.
        """
        if len(find) != len(proposals):
            raise ValueError(f"find has {len(find)} entries for {len(proposals)} images")
        counts = [len(p) for p in proposals]
        all_scores = F.softmax(class_logits, -1).split(counts)
        all_boxes = self.box_coder.decode(box_regression, proposals).split(counts)
        out: tuple[list[Tensor], list[Tensor], list[Tensor]] = ([], [], [])
        for i, (boxes, scores, labels) in enumerate(zip(*detections)):
            missing = [c for c in dict.fromkeys(find[i]) if not bool((labels == c).any())]
            if missing and counts[i]:
                wanted = torch.tensor(missing, dtype=torch.int64, device=labels.device)
                best = all_scores[i][:, wanted].argmax(dim=0)                     # (F,) RoI indices
                found = box_ops.clip_boxes_to_image(all_boxes[i][best, wanted], image_shapes[i])
                boxes = torch.cat([boxes, found.to(boxes.dtype)])
                scores = torch.cat([scores, all_scores[i][best, wanted].to(scores.dtype)])
                labels = torch.cat([labels, wanted])
            for kept, part in zip(out, (boxes, scores, labels)):
                kept.append(part)
        return out

    def fused_mask_logits(self, features: Tensor, boxes: list[Tensor], labels: list[Tensor],
                          returned: list[Tensor] | None = None) -> Tensor:
        """Mask logits ``(sum D_i, 3, M, M)`` of per-image boxes ``(D_i, 4)`` with labels
        ``(D_i,)``: stage 1 of each label, plus stage 2 for relook. With ``returned`` (per image a
        ``(D_i,)`` bool), only those detections' logits, ``(sum |returned_i|, 3, M, M)``; the
        relook density map is still made from every detection's stage 1 (without relook, only the
        returned detections' stage 1 is computed)."""
        if returned is not None and self.relook_conv is None:
            boxes, labels = ([x[r] for x, r in zip(part, returned)] for part in (boxes, labels))
            returned = None
        m = self.mask_size
        total = sum(len(b) for b in boxes)
        if total == 0:
            return features.new_zeros((0, NUM_MASK_CLASSES, m, m))
        stage1 = self.stage1_logits(self.res5(self.roi_features(features, boxes)), torch.cat(labels))
        kept = stage1 if returned is None else stage1[torch.cat(returned)]
        if self.relook_conv is not None and len(kept):
            rois = boxes if returned is None else [b[r] for b, r in zip(boxes, returned)]
            kept = kept + self.stage2_logits(features, boxes, stage1, rois)
        return kept.float()


def returned_detections(scores: Tensor, labels: Tensor, min_score: Tensor, find: list[int] | tuple[int, ...] = ()
                        ) -> Tensor:
    """``(D,) bool``: which of one image's detections (``(D,)`` scores and labels in 1..K) reach
    ``min_score[label]`` (``(K + 1,)``), or are the most confident detection of a class in
    ``find``."""
    keep = scores >= min_score.to(scores.dtype)[labels]
    for class_id in find:
        mine = torch.where(labels == int(class_id))[0]
        if len(mine):
            keep[mine[scores[mine].argmax()]] = True
    return keep


def _mask_loss(logits: Tensor, targets: Tensor, class_weights: tuple[float, ...] | None = None) -> Tensor:
    """Softmax cross-entropy over ``(P, 3, M, M)`` logits and ``(P, M, M)`` labels 0/1/2: the mean,
    or with ``class_weights`` (background, visible, occluded) the weighted mean; 0 (with a graph)
    for P = 0."""
    if logits.shape[0] == 0:
        return logits.sum() * 0.0
    weight = None if class_weights is None else torch.tensor(class_weights, dtype=torch.float32,
                                                             device=logits.device)
    return F.cross_entropy(logits, targets, weight=weight)
