"""Where a segmenter loses objects: at the proposals, the classifier or the score threshold, by visible fraction.

For every ground-truth (GT) object of an evaluation, three nested stages, each a box test at
IoU >= :data:`IOU` against the object's amodal box (the box around its visible + occluded mask):

* *proposal*: some RPN proposal (of the ``rpn_post_nms_test`` the box head sees) covers it;
* *detected*: a detection of its class covers it, at any score the model keeps
  (``config.score_thresh``, 0.05 by default);
* *>= threshold*: such a detection scores at least the PQ score threshold.

Objects are binned by their true visible fraction as ``pilepick eval``'s recall breakdown bins them
(:data:`~pilepick.segment.breakdown.VISIBLE_BINS`); wholly hidden objects (no visible pixel, some
occluded ones) are counted apart. That recall also asks the visible masks to match (IoU >= 0.5), so
it is at most the last stage. A drop from *proposal* to *detected* is the box head's
classification; from *detected* to *>= threshold*, low scores.

The proposals and detections are read while the model predicts (:class:`StageRecorder`, forward
hooks on the model and its RPN), so ``pilepick eval --recall-stages`` costs no second pass:

    with StageRecorder(model) as recorder:
        images = predict_dataset(model, dataset, indices)
    stages = recall_stages([im.gt for im in images], recorder.images, score_threshold)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn
from torchvision.ops import box_iou

from pilepick.core.errors import InvalidArgumentError
from pilepick.core.instance import Instance
from pilepick.segment.breakdown import VISIBLE_BINS, visible_bin

__all__ = ["HIDDEN_LABEL", "IOU", "ImageDetections", "RecallStages", "StageCounts", "StageRecorder",
           "object_stages", "recall_stages"]

#: Box IoU at which a proposal or a detection covers a GT object.
IOU = 0.5
#: The row of the wholly hidden GT objects.
HIDDEN_LABEL = "hidden (no visible pixel)"


@dataclass(frozen=True)
class ImageDetections:
    """What the model saw in one image, in the image's pixels: ``proposals`` ``(P, 4)`` and the
    detections' ``boxes`` ``(D, 4)`` (x0, y0, x1, y1, float32), ``labels`` ``(D,)`` int64 and
    ``scores`` ``(D,)`` float32."""

    proposals: Tensor
    boxes: Tensor
    labels: Tensor
    scores: Tensor


class StageRecorder:
    """Records each image's RPN proposals and detections while ``model`` predicts (eval mode).

    Use as a context manager around the calls to the model (e.g. ``predict_dataset``), or
    :meth:`attach` and :meth:`detach`; afterwards :attr:`images` holds one :class:`ImageDetections`
    per image, in call order. The proposals are
    mapped from the model's resized frame back to the image's pixels, like its detections.
    """

    def __init__(self, model: nn.Module) -> None:
        self.model = model
        self.images: list[ImageDetections] = []
        self._proposals: list[Tensor] | None = None
        self._sizes: list[tuple[int, int]] = []
        self._handles: list[Any] = []

    def attach(self) -> StageRecorder:
        """Start recording (hooks on the model and its RPN); returns self."""
        if not self._handles:
            self._handles = [self.model.rpn.register_forward_hook(self._on_rpn),
                             self.model.register_forward_hook(self._on_model)]
        return self

    def detach(self) -> None:
        """Stop recording; :attr:`images` stays."""
        for handle in self._handles:
            handle.remove()
        self._handles = []

    def __enter__(self) -> StageRecorder:
        return self.attach()

    def __exit__(self, *exc: object) -> None:
        self.detach()

    def _on_rpn(self, module: nn.Module, inputs: tuple, output: tuple) -> None:
        batch = inputs[0]  # the ImageList of resized images
        self._proposals = [p.detach().float().cpu() for p in output[0]]
        self._sizes = [tuple(int(v) for v in size) for size in batch.image_sizes]

    def _on_model(self, module: nn.Module, inputs: tuple, output: Any) -> None:
        if not isinstance(output, list) or self._proposals is None:  # train mode: losses, nothing to record
            return
        for image, proposals, (h, w), det in zip(inputs[0], self._proposals, self._sizes, output):
            height, width = int(image.shape[-2]), int(image.shape[-1])
            scale = torch.tensor([width / w, height / h, width / w, height / h])
            self.images.append(ImageDetections(proposals * scale, det["boxes"].detach().float().cpu(),
                                               det["labels"].detach().cpu(), det["scores"].detach().float().cpu()))
        self._proposals = None


def _amodal_boxes(gt: Sequence[Instance]) -> tuple[list[int], Tensor]:
    """(positions in ``gt`` of the objects with an amodal pixel, their ``(N, 4)`` amodal boxes
    x0, y0, x1 + 1, y1 + 1 as the training targets have them)."""
    keep, boxes = [], []
    for k, inst in enumerate(gt):
        amodal = inst.visible | inst.occluded
        rows, cols = np.flatnonzero(amodal.any(axis=1)), np.flatnonzero(amodal.any(axis=0))
        if len(rows):
            keep.append(k)
            boxes.append((cols[0], rows[0], cols[-1] + 1, rows[-1] + 1))
    return keep, torch.tensor(boxes, dtype=torch.float32).reshape(-1, 4)


def object_stages(gt: Sequence[Instance], seen: ImageDetections, threshold: float, iou: float = IOU
                  ) -> list[tuple[int | None, tuple[bool, bool, bool]]]:
    """Per GT object with an amodal pixel: its visible-fraction bin (an index into
    :data:`VISIBLE_BINS`; None for a wholly hidden one) and whether it passed each stage
    (proposal, detected, >= ``threshold``)."""
    keep, boxes = _amodal_boxes(gt)
    best = (box_iou(boxes, seen.proposals).max(1).values if len(seen.proposals) and len(boxes)
            else torch.zeros(len(boxes)))
    out: list[tuple[int | None, tuple[bool, bool, bool]]] = []
    for j, k in enumerate(keep):
        inst = gt[k]
        visible = int(np.count_nonzero(inst.visible))
        fraction = visible / (visible + int(np.count_nonzero(inst.occluded)))
        same = seen.labels == inst.class_id
        covers = box_iou(boxes[j:j + 1], seen.boxes[same])[0] >= iou
        scored = covers & (seen.scores[same] >= threshold)
        out.append((visible_bin(fraction) if visible else None,
                    (bool(best[j] >= iou), bool(covers.any()), bool(scored.any()))))
    return out


@dataclass(frozen=True)
class StageCounts:
    """One row: ``objects`` GT objects, and how many passed each stage. ``scored <= detected``
    always; ``detected`` may exceed ``proposal``, as a detection's box is regressed from its
    proposal and can cover an object that no proposal covers at the IoU."""

    label: str
    objects: int
    proposal: int
    detected: int
    scored: int

    def shares(self) -> tuple[float, float, float] | None:
        """The three stages as fractions of :attr:`objects` in [0, 1], None for an empty row."""
        if not self.objects:
            return None
        return (self.proposal / self.objects, self.detected / self.objects, self.scored / self.objects)


@dataclass(frozen=True)
class RecallStages:
    """The stages over an evaluation: a row per visible-fraction bin (:data:`VISIBLE_BINS`, in
    order), the wholly hidden objects apart, the ``images`` counted, and the settings."""

    bins: tuple[StageCounts, ...]
    hidden: StageCounts
    images: int
    score_threshold: float
    iou: float = IOU

    def table(self) -> str:
        """Markdown, shares in %."""
        lines = [f"recall stages on {self.images} images (box IoU >= {self.iou:g} with the amodal box; "
                 f"score threshold {self.score_threshold:g}):", "",
                 "| visible fraction | objects | proposal | detected (any score) | >= threshold |",
                 "|---|---|---|---|---|"]
        for row in (*self.bins, self.hidden):
            shares = row.shares()
            cells = ["-"] * 3 if shares is None else [f"{100 * s:.0f} %" for s in shares]
            lines.append(f"| {row.label} | {row.objects} | " + " | ".join(cells) + " |")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (counts)."""
        return {"images": self.images, "score_threshold": self.score_threshold, "iou": self.iou,
                "bins": [asdict(b) for b in self.bins], "hidden": asdict(self.hidden)}


def recall_stages(gts: Sequence[Sequence[Instance]], seen: Sequence[ImageDetections], threshold: float,
                  iou: float = IOU) -> RecallStages:
    """:class:`RecallStages` of images' GT (``gts``, one list per image) against what the model saw
    in each (``seen``, e.g. :attr:`StageRecorder.images`, in the same order); InvalidArgumentError
    when the counts differ."""
    if len(gts) != len(seen):
        raise InvalidArgumentError(f"{len(gts)} images of ground truth but {len(seen)} of detections: "
                                   "record exactly the images scored, one model call each")
    counts = np.zeros((len(VISIBLE_BINS) + 1, 4), int)  # objects, proposal, detected, scored; last row hidden
    for gt, image in zip(gts, seen):
        for bin_index, flags in object_stages(gt, image, threshold, iou):
            counts[len(VISIBLE_BINS) if bin_index is None else bin_index] += (1, *flags)
    labels = [label for label, _, _ in VISIBLE_BINS] + [HIDDEN_LABEL]
    rows = [StageCounts(label, *(int(v) for v in row)) for label, row in zip(labels, counts)]
    return RecallStages(tuple(rows[:-1]), rows[-1], len(gts), threshold, iou)
