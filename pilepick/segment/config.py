"""Configuration of the instance occlusion segmentation models (Mask R-CNN C4, 3-class masks).

Two presets:

* :meth:`SegmenterConfig.cpu` (the dataclass defaults): ResNet-18 C4 at half width (32
  channels in conv1/res2, 256 in res5) with GroupNorm, trained from scratch on 320x240 images,
  anchors 16/32/64/128 px, 64 RoIs per image, fewer RPN proposals and at most 50 detections,
  sized so that training fits 2 hours and inference 0.3 s per image on a 2-core CPU.
* :meth:`SegmenterConfig.paper`: the paper's and the authors' code's values (ResNet-50 C4 at
  full width, short side 600 / long side 1000, anchor scales (4, 8, 16, 32) x stride 16, RPN hidden 512,
  512 RoIs, 12000/2000 train and 6000/1000 test proposals).

Where the paper and the authors' code state a value, the field's comment says which one.

Input (``input``): ``"rgb"`` (default, the paper's setting) or ``"rgbd"``, RGB plus the
camera's depth as a fourth channel (see :attr:`SegmenterConfig.input_channels`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from pilepick.core.checks import check_finite, check_positive_int  # check_positive_int also importable from here
from pilepick.core.errors import InvalidArgumentError

__all__ = ["BACKBONES", "DEPTH_MEAN_M", "DEPTH_STD_M", "INPUTS", "LOSS_SETTINGS", "NORMS", "SAMPLING_SETTINGS",
           "SCALE_SETTINGS", "TEST_SETTINGS", "VARIANTS", "WIDTH_SETTINGS", "SegmenterConfig"]

#: Model variants: stage-1 softmax masks, the same with the mask loss doubled, relook, and the
#: peer "maskrcnn": torchvision's stock Mask R-CNN, binary visible masks (pilepick.segment.stock).
VARIANTS = ("softmax", "softmax_x2", "relook", "maskrcnn")
#: ResNet depths usable as the C4 backbone.
BACKBONES = ("resnet18", "resnet34", "resnet50", "resnet101")
#: Normalisation layers: GroupNorm (default; trains from scratch at batch 1-2) or BatchNorm.
NORMS = ("group", "batch")
#: Fields that shape only the training loss, not the model's parameters or outputs (so weights
#: trained with other values may start a run with ``--init``).
LOSS_SETTINGS = ("mask_class_weights", "relook_stage1_loss", "roi_occlusion_power")
#: Fields that set only which proposals and RoIs training draws (no parameter, and no output at
#: inference): weights trained with other values may start a run with ``--init``.
SAMPLING_SETTINGS = ("rpn_pre_nms_train", "rpn_post_nms_train", "rpn_batch_per_image", "rpn_positive_fraction",
                     "rois_per_image", "roi_positive_fraction")
#: Fields that set the input scale and the anchors' side lengths but no parameter's shape: weights
#: trained at one scale may start a run at another with ``--init`` (with as many anchor sizes).
SCALE_SETTINGS = ("min_size", "max_size", "anchor_sizes")
#: Fields that act only on a trained model's outputs, at test time: weights made with other values
#: may start a run with ``--init``.
TEST_SETTINGS = ("rpn_post_nms_test", "occluded_logit_bias")
#: Fields that set layer widths: weights an integer factor narrower may start a run with ``--init``,
#: computing their function (:mod:`pilepick.segment.widen`).
WIDTH_SETTINGS = ("base_width", "res5_channels")
#: Model inputs: RGB (3 channels), or RGB and depth (4 channels).
INPUTS = ("rgb", "rgbd")

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
#: Mean and standard deviation of the default top camera's depth (metres, camera-frame z) over
#: every pixel of the 1,600 train images of ``pilepick dataset sim --num-scenes 2000`` (seed 0,
#: 10 objects, 320 x 240, depth PNGs in mm): 0.9449 and 0.0720, no missing pixel, 0.58 .. 1.0 m;
#: 60 images of another seed give 0.9463 / 0.0707. The camera is 1.0 m above the floor: half of
#: the pixels see the floor at 1.0 m.
DEPTH_MEAN_M = 0.945
DEPTH_STD_M = 0.072

#: The C4 feature map has stride 16 (conv1 .. res4).
FEATURE_STRIDE = 16


@dataclass(frozen=True)
class SegmenterConfig:
    """Everything that fixes the model's structure and its train / test behaviour.

    Attributes:
        num_classes: foreground classes K; labels are 1..K (0 is background). The model's
            label is used as the catalog class id.
        variant: ``"softmax"``, ``"softmax_x2"`` (mask loss x2), ``"relook"`` (paper), or
            ``"maskrcnn"`` (the stock torchvision peer, :mod:`pilepick.segment.stock`).
        backbone: ResNet depth of the C4 trunk (conv1..res4) and of the res5 head.
        base_width: channels of conv1/res2 (64 = the standard ResNet); smaller values
            narrow every stage proportionally (CPU default 32; tests use less).
        res5_channels: output channels of the res5 RoI head (None, the default: the trunk's
            width, ``8 x base_width x expansion``; 256 for the CPU preset). A wider res5 gives
            the box, class and mask heads more capacity at the RoIs' cost. Weights an integer
            factor narrower in it or in ``base_width`` start such a model unchanged in function
            (:mod:`pilepick.segment.widen`). A multiple of 4 for ResNet-50/101 (bottlenecks); None
            for the ``maskrcnn`` peer, which has no res5.
        norm: ``"group"`` (GroupNorm, gcd(32, channels) groups) or ``"batch"``. The authors
            froze ImageNet BatchNorm; we train from scratch, so it is trainable here.
        min_size, max_size: images are resized so the short side is ``min_size`` unless the
            long side would exceed ``max_size`` (paper: 600 / 1000).
        image_mean, image_std: per-channel RGB normalisation of [0, 1] images.
        input: ``"rgb"`` (default) or ``"rgbd"``: images of ``(4, H, W)``, RGB in [0, 1] and the
            depth in metres (camera-frame z, as the sim renders it and a depth camera gives it).
        depth_mean, depth_std: normalisation of the depth channel, metres (default
            :data:`DEPTH_MEAN_M` = 0.945 and :data:`DEPTH_STD_M` = 0.072, measured on sim piles
            of the default top camera). A missing depth (0, NaN or inf: what a depth file
            stores as 0 and a sensor gives where it sees nothing) is set to ``depth_mean``, so it
            is 0 after normalisation. Unused for ``"rgb"``.
        anchor_sizes: anchor side lengths in input pixels (code: scales (4, 8, 16, 32)
            x stride 16 = 64..512 px; the paper only says four scales). ``aspect_ratios``:
            code (0.5, 1, 2); the paper says three ratios.
        rpn_hidden_channels: RPN 3x3 conv width (paper: 512, not Mask R-CNN's 1024).
        rpn_pre_nms_train, rpn_post_nms_train, rpn_pre_nms_test, rpn_post_nms_test: proposals
            kept before / after RPN NMS (code: 12000/2000 train, 6000/1000 test).
        rpn_nms_thresh, rpn_fg_iou, rpn_bg_iou, rpn_batch_per_image, rpn_positive_fraction:
            Faster R-CNN's RPN defaults (0.7, 0.7, 0.3, 256, 0.5).
        rois_per_image, roi_positive_fraction, roi_fg_iou, roi_bg_iou: RoI sampling (paper
            and code: 512 RoIs, foreground IoU >= 0.5). The positive fraction follows the
            code, 25 %; the paper's "foreground:background = 1:4" is 0.2.
        roi_size: RoIAlign output side for the box and mask heads (code: 7; res5 runs at
            stride 1 so the mask deconv makes 14x14).
        roi_sampling_ratio: RoIAlign bilinear samples per bin side.
        mask_channels: channels of the 2x2 stride-2 mask deconv (code: 256).
        score_thresh, nms_thresh, detections_per_img: inference (code: 0.05, 0.3, 100).
        relook_stage1_loss: relook loss = CE(stage 1) + CE(stage 1 + stage 2) when True (the
            authors' deployed code, default); False keeps only the loss on the fused result,
            as the paper's text describes.
        mask_class_weights: weights of background, visible and occluded pixels in the 3-class
            mask cross-entropy (a weighted mean; default ``(1, 1, 1)``, the paper's plain
            softmax loss). Occluded pixels are the rare class; a larger third weight pushes
            the model to predict more of them. A loss setting only: ``--init`` weights may
            have been trained with other values. The ``maskrcnn`` peer's binary masks take none.
        roi_occlusion_power: None (default): torchvision's RoI sampling, positives drawn
            uniformly from the matching proposals. A number p >= 0: each ground-truth instance's
            share of the sampled positives is proportional to its visible fraction to the power
            -p (:mod:`pilepick.segment.sampling`; 0 every instance alike, 1 inversely with the
            visible fraction), so heavily occluded objects are trained on more often. A loss
            setting, like ``mask_class_weights``; not for the ``maskrcnn`` peer.
        occluded_logit_bias: test time only: added to every pixel's occluded logit before the
            3-class argmax that makes the masks (default 0, the trained logits as they are). A
            shift of the prior toward the rare class: larger occluded masks, fewer empty ones,
            the detections and their scores unchanged (the README's "Occluded-logit bias at test time").
            Not for the ``maskrcnn`` peer.
    """

    num_classes: int
    variant: str = "relook"
    backbone: str = "resnet18"
    base_width: int = 32
    res5_channels: int | None = None
    norm: str = "group"
    min_size: int = 240
    max_size: int = 320
    image_mean: tuple[float, ...] = IMAGENET_MEAN
    image_std: tuple[float, ...] = IMAGENET_STD
    input: str = "rgb"
    depth_mean: float = DEPTH_MEAN_M
    depth_std: float = DEPTH_STD_M
    anchor_sizes: tuple[int, ...] = (16, 32, 64, 128)
    aspect_ratios: tuple[float, ...] = (0.5, 1.0, 2.0)
    rpn_hidden_channels: int = 256
    rpn_pre_nms_train: int = 2000
    rpn_post_nms_train: int = 500
    rpn_pre_nms_test: int = 1000
    rpn_post_nms_test: int = 100
    rpn_nms_thresh: float = 0.7
    rpn_fg_iou: float = 0.7
    rpn_bg_iou: float = 0.3
    rpn_batch_per_image: int = 256
    rpn_positive_fraction: float = 0.5
    rois_per_image: int = 64
    roi_positive_fraction: float = 0.25
    roi_fg_iou: float = 0.5
    roi_bg_iou: float = 0.5
    roi_size: int = 7
    roi_sampling_ratio: int = 2
    mask_channels: int = 256
    score_thresh: float = 0.05
    nms_thresh: float = 0.3
    detections_per_img: int = 50
    relook_stage1_loss: bool = True
    mask_class_weights: tuple[float, ...] = (1.0, 1.0, 1.0)
    roi_occlusion_power: float | None = None
    occluded_logit_bias: float = 0.0

    def __post_init__(self) -> None:
        for name in ("image_mean", "image_std", "anchor_sizes", "aspect_ratios", "mask_class_weights"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        _check_choice("variant", self.variant, VARIANTS)
        _check_choice("backbone", self.backbone, BACKBONES)
        _check_choice("norm", self.norm, NORMS)
        _check_choice("input", self.input, INPUTS)
        for name in ("depth_mean", "depth_std"):
            if not _is_positive_number(getattr(self, name)):
                raise InvalidArgumentError(f"{name} must be a number of metres > 0, got {getattr(self, name)!r}")
        for name in ("num_classes", "base_width", "min_size", "max_size", "rpn_hidden_channels",
                     "rpn_pre_nms_train", "rpn_post_nms_train", "rpn_pre_nms_test",
                     "rpn_post_nms_test", "rpn_batch_per_image", "rois_per_image", "roi_size",
                     "roi_sampling_ratio", "mask_channels", "detections_per_img"):
            check_positive_int(name, getattr(self, name))
        _check_res5_channels(self.res5_channels, self.backbone, self.variant)
        if not isinstance(self.relook_stage1_loss, bool):
            raise InvalidArgumentError(
                f"relook_stage1_loss must be a bool, got {self.relook_stage1_loss!r}")
        _check_mask_class_weights(self.mask_class_weights, self.variant)
        object.__setattr__(self, "mask_class_weights", tuple(float(w) for w in self.mask_class_weights))
        _check_roi_occlusion_power(self.roi_occlusion_power, self.variant)
        if self.roi_occlusion_power is not None:
            object.__setattr__(self, "roi_occlusion_power", float(self.roi_occlusion_power))
        _check_occluded_logit_bias(self.occluded_logit_bias, self.variant)
        object.__setattr__(self, "occluded_logit_bias", float(self.occluded_logit_bias))
        if self.max_size < self.min_size:
            raise InvalidArgumentError(
                f"max_size {self.max_size} must be >= min_size {self.min_size}"
            )
        for name in ("rpn_nms_thresh", "rpn_fg_iou", "rpn_bg_iou", "rpn_positive_fraction",
                     "roi_positive_fraction", "roi_fg_iou", "roi_bg_iou", "score_thresh",
                     "nms_thresh"):
            _check_fraction(name, getattr(self, name))
        if len(self.image_mean) != 3 or len(self.image_std) != 3 or min(self.image_std) <= 0:
            raise InvalidArgumentError(
                f"image_mean {self.image_mean} and image_std {self.image_std} must hold 3 values "
                "each, std > 0"
            )
        if not self.anchor_sizes or not self.aspect_ratios:
            raise InvalidArgumentError("anchor_sizes and aspect_ratios must not be empty")
        if min(self.anchor_sizes) <= 0 or min(self.aspect_ratios) <= 0:
            raise InvalidArgumentError(
                f"anchor_sizes {self.anchor_sizes} and aspect_ratios {self.aspect_ratios} "
                "must be > 0"
            )

    @classmethod
    def cpu(cls, num_classes: int, variant: str = "relook", **overrides: Any) -> SegmenterConfig:
        """The CPU default (the dataclass defaults), with ``overrides`` applied."""
        return cls(num_classes=num_classes, variant=variant, **overrides)

    @classmethod
    def paper(cls, num_classes: int, variant: str = "relook", **overrides: Any) -> SegmenterConfig:
        """The paper's / authors' code's values (see the class docstring per field)."""
        values: dict[str, Any] = dict(
            backbone="resnet50",
            base_width=64,
            min_size=600,
            max_size=1000,
            anchor_sizes=tuple(s * FEATURE_STRIDE for s in (4, 8, 16, 32)),
            rpn_hidden_channels=512,
            rpn_pre_nms_train=12000,
            rpn_post_nms_train=2000,
            rpn_pre_nms_test=6000,
            rpn_post_nms_test=1000,
            rois_per_image=512,
            detections_per_img=100,
        )
        values.update(overrides)
        return cls(num_classes=num_classes, variant=variant, **values)

    @property
    def mask_loss_weight(self) -> float:
        """Weight of the stage-1 mask loss: 2 for ``softmax_x2``, else 1."""
        return 2.0 if self.variant == "softmax_x2" else 1.0

    @property
    def input_channels(self) -> int:
        """Channels of the model's input images: 3 for ``"rgb"``, 4 for ``"rgbd"``."""
        return 4 if self.input == "rgbd" else 3

    @property
    def channel_mean(self) -> tuple[float, ...]:
        """Per-channel normalisation mean of the input: ``image_mean`` (+ ``depth_mean``)."""
        return self.image_mean + ((float(self.depth_mean),) if self.input == "rgbd" else ())

    @property
    def channel_std(self) -> tuple[float, ...]:
        """Per-channel normalisation std of the input: ``image_std`` (+ ``depth_std``)."""
        return self.image_std + ((float(self.depth_std),) if self.input == "rgbd" else ())

    @property
    def relook(self) -> bool:
        """Whether the model has the relook (density map) second stage."""
        return self.variant == "relook"

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict (tuples become lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SegmenterConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise InvalidArgumentError."""
        if not isinstance(data, dict):
            raise InvalidArgumentError(f"config must be a dict, got {type(data).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InvalidArgumentError(f"unknown config keys {unknown}; expected some of {sorted(known)}")
        if "num_classes" not in data:
            raise InvalidArgumentError("config has no 'num_classes'")
        return cls(**data)

    def replace(self, **changes: Any) -> SegmenterConfig:
        """Copy with fields changed (validated again)."""
        return replace(self, **changes)


def _is_positive_number(value: Any) -> bool:
    """A finite int or float > 0 (not a bool)."""
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value) and value > 0


def _check_res5_channels(channels: Any, backbone: str, variant: str) -> None:
    """None, or a positive int that a bottleneck stage can make (a multiple of its expansion, 4);
    None for the ``maskrcnn`` peer, whose heads have no res5."""
    if channels is None:
        return
    check_positive_int("res5_channels", channels)
    if variant == "maskrcnn":
        raise InvalidArgumentError(f"res5_channels must be None for the maskrcnn peer (its RoI heads have no res5), "
                                   f"got {channels}")
    if backbone in ("resnet50", "resnet101") and channels % 4:
        raise InvalidArgumentError(f"res5_channels of a {backbone} must be a multiple of 4 (its bottleneck "
                                   f"expansion), got {channels}")


def _check_occluded_logit_bias(bias: Any, variant: str) -> None:
    """A finite number; nonzero only for the 3-class softmax masks (not the ``maskrcnn`` peer)."""
    check_finite("occluded_logit_bias", bias)
    if bias != 0 and variant == "maskrcnn":
        raise InvalidArgumentError(
            f"occluded_logit_bias {bias!r} needs 3-class softmax masks; the 'maskrcnn' peer has none")


def _check_mask_class_weights(weights: tuple[Any, ...], variant: str) -> None:
    if len(weights) != 3 or not all(_is_positive_number(w) for w in weights):
        raise InvalidArgumentError(
            f"mask_class_weights must be 3 numbers > 0 (background, visible, occluded), got {list(weights)}")
    if variant == "maskrcnn" and tuple(weights) != (1.0, 1.0, 1.0):
        raise InvalidArgumentError(
            f"mask_class_weights {list(weights)} need the 3-class masks; the maskrcnn peer's masks are binary")


def _check_roi_occlusion_power(power: Any, variant: str) -> None:
    if power is None:
        return
    if isinstance(power, bool) or not isinstance(power, (int, float)) or not (math.isfinite(power) and power >= 0):
        raise InvalidArgumentError(f"roi_occlusion_power must be None or a number >= 0, got {power!r}")
    if variant == "maskrcnn":
        raise InvalidArgumentError(
            f"roi_occlusion_power {power!r} needs this project's RoI heads; the maskrcnn peer uses torchvision's")


def _check_choice(name: str, value: Any, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise InvalidArgumentError(f"{name} must be one of {choices}, got {value!r}")


def _check_fraction(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
        math.isfinite(value) and 0.0 <= value <= 1.0
    ):
        raise InvalidArgumentError(f"{name} must be a number in [0, 1], got {value!r}")
