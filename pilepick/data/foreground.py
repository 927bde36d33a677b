"""Foreground masks of instance images taken on a dark background, as the paper extracts them.

Two methods:

* **Threshold** (:func:`threshold_mask`): pixel-value thresholding of the brightest channel,
  then morphological clean-up and keeping the largest connected components. It fails where the
  object is as dark as the backdrop (black gloves, faces turned away from the light).
* **CNN** (:func:`train_foreground_cnn`): a small U-Net-like network trained on the threshold
  masks as (noisy) labels, following the paper (and Dwibedi et al. 2017). During training the
  object region of the input is randomly darkened, with its label kept, so the network learns
  that dark pixels inside an object's outline are still object: this is how it generalises past
  the thresholding failures instead of copying them.

:func:`extract_masks` and :func:`extract_folder_masks` run either on images a user brings;
:func:`pilepick.data.items.evaluate_extraction` scores both against the exact masks of rendered
items. This module knows nothing of item sets (``data.items`` imports it, not the reverse).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn
from torch.nn import functional as F
from tqdm import tqdm

from pilepick.core.checks import IMAGE_SUFFIXES
from pilepick.core.io import read_rgb, write_mask
from pilepick.core.errors import AssetFileError, InvalidArgumentError

__all__ = [
    "METHODS",
    "CNNConfig",
    "ForegroundCNN",
    "ForegroundNet",
    "ThresholdConfig",
    "clean_mask",
    "extract_folder_masks",
    "extract_masks",
    "mask_iou",
    "threshold_mask",
    "train_foreground_cnn",
]

METHODS = ("threshold", "cnn")


# --- thresholding ----------------------------------------------------------------------------


@dataclass(frozen=True)
class ThresholdConfig:
    """Pixel-value thresholding of the brightest channel (max of R, G, B).

    Attributes:
        threshold: A grey level (pixels above it are foreground); ``"auto"``: the backdrop's level
            estimated from the image border (its ``border_quantile``) plus ``margin``, which
            assumes the object does not cover the border; ``"otsu"``: Otsu's threshold.
        border: Width of the border strip used by ``"auto"``, pixels.
        border_quantile: Quantile of the border's grey levels taken as the backdrop's level.
        margin: Grey levels added to the backdrop's level by ``"auto"``.
        open_radius: Radius of the opening that removes specks, pixels (0: none).
        close_radius: Radius of the closing that bridges small gaps, pixels (0: none).
        keep_ratio: Connected components smaller than this fraction of the largest are dropped.
        fill_holes: Fill holes fully enclosed by foreground (off: a ring stays a ring).
    """

    threshold: float | str = "auto"
    border: int = 4
    border_quantile: float = 0.995
    margin: float = 4.0
    open_radius: int = 1
    close_radius: int = 2
    keep_ratio: float = 0.1
    fill_holes: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.threshold, str):
            if self.threshold not in ("auto", "otsu"):
                raise InvalidArgumentError(f"threshold {self.threshold!r} must be a grey level, 'auto' or 'otsu'")
        elif not 0 <= float(self.threshold) < 255:
            raise InvalidArgumentError(f"threshold {self.threshold} must be in [0, 255)")
        if self.border < 1 or not 0.0 < self.border_quantile <= 1.0:
            raise InvalidArgumentError(f"border {self.border} must be >= 1 and border_quantile "
                                       f"{self.border_quantile} in (0, 1]")
        if self.open_radius < 0 or self.close_radius < 0 or not 0.0 <= self.keep_ratio <= 1.0:
            raise InvalidArgumentError(f"open_radius {self.open_radius} and close_radius {self.close_radius} must "
                                       f"be >= 0 and keep_ratio {self.keep_ratio} in [0, 1]")


def _check_rgb(rgb: np.ndarray) -> np.ndarray:
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        got = f"shape {rgb.shape} dtype {rgb.dtype}" if isinstance(rgb, np.ndarray) else type(rgb).__name__
        raise InvalidArgumentError(f"image must be an (H, W, 3) uint8 RGB array, got {got}")
    return rgb


def _threshold_value(grey: np.ndarray, config: ThresholdConfig) -> float:
    if config.threshold == "otsu":
        value, _ = cv2.threshold(grey, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        return float(value)
    if config.threshold == "auto":
        b = min(config.border, max(1, min(grey.shape) // 4))
        strip = np.concatenate([grey[:b].ravel(), grey[-b:].ravel(), grey[:, :b].ravel(), grey[:, -b:].ravel()])
        return float(np.quantile(strip, config.border_quantile)) + config.margin
    return float(config.threshold)


def threshold_mask(rgb: np.ndarray, config: ThresholdConfig | None = None) -> np.ndarray:
    """Foreground of an (H, W, 3) uint8 image on a dark background, as (H, W) bool."""
    config = config or ThresholdConfig()
    grey = _check_rgb(rgb).max(axis=2)
    return clean_mask(grey > _threshold_value(grey, config), config)


def _disk(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def clean_mask(mask: np.ndarray, config: ThresholdConfig | None = None) -> np.ndarray:
    """Opening, closing, dropping small components (and optionally filling holes) of a (H, W) mask."""
    config = config or ThresholdConfig()
    out = np.asarray(mask).astype(np.uint8)
    if config.open_radius:
        out = cv2.morphologyEx(out, cv2.MORPH_OPEN, _disk(config.open_radius))
    if config.close_radius:
        out = cv2.morphologyEx(out, cv2.MORPH_CLOSE, _disk(config.close_radius))
    count, labels, stats, _ = cv2.connectedComponentsWithStats(out, connectivity=8)
    if count > 1:
        areas = stats[1:, cv2.CC_STAT_AREA]
        keep = np.zeros(count, dtype=bool)
        keep[1:] = areas >= config.keep_ratio * areas.max()
        out = keep[labels].astype(np.uint8)
    if config.fill_holes:
        count, labels = cv2.connectedComponents(1 - out, connectivity=4)
        border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
        hole = np.ones(count, dtype=bool)
        hole[border] = False
        out = out | hole[labels]
    return out.astype(bool)


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two (H, W) masks; 1.0 when both are empty."""
    a, b = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    if a.shape != b.shape:
        raise InvalidArgumentError(f"mask shapes differ: {a.shape} and {b.shape}")
    union = int(np.count_nonzero(a | b))
    return 1.0 if union == 0 else int(np.count_nonzero(a & b)) / union


# --- the network -----------------------------------------------------------------------------


@dataclass(frozen=True)
class CNNConfig:
    """The foreground network and its training.

    The network is fully convolutional: it trains on random square crops and predicts whole
    images at their own resolution (images with a side above ``max_size`` are shrunk first).

    Attributes:
        crop_size: Side of the training crops, pixels (a multiple of 4).
        max_size: Images whose longer side exceeds this are shrunk to it for the network, pixels.
        channels: Feature channels of the first level (doubled at each of the 2 downsamplings).
        iterations: Training steps (Adam, warm-up then cosine decay).
        batch_size: Crops per step.
        lr: Peak learning rate.
        weight_decay: L2 penalty added to the gradients.
        darken: Range of the factor the object region (by its label) is multiplied with during
            training, under a smooth random field; (1, 1) disables it.
        seed: Seed of the weights' initialisation and of the batches and augmentations.
        threads: torch threads while training and predicting (None: leave torch's setting).
    """

    crop_size: int = 96
    max_size: int = 256
    channels: int = 12
    iterations: int = 250
    batch_size: int = 8
    lr: float = 3e-3
    weight_decay: float = 1e-5
    darken: tuple[float, float] = (0.1, 1.0)
    seed: int = 0
    threads: int | None = None

    def __post_init__(self) -> None:
        if self.crop_size < 16 or self.crop_size % 4 or self.max_size < self.crop_size:
            raise InvalidArgumentError(f"crop_size {self.crop_size} must be a multiple of 4, >= 16, and "
                                       f"max_size {self.max_size} at least crop_size")
        if self.channels < 1 or self.iterations < 1 or self.batch_size < 1 or not self.lr > 0:
            raise InvalidArgumentError(f"channels {self.channels}, iterations {self.iterations}, batch_size "
                                       f"{self.batch_size} must be >= 1 and lr {self.lr} > 0")
        lo, hi = self.darken
        if not 0.0 < lo <= hi <= 1.0:
            raise InvalidArgumentError(f"darken {self.darken} must be a range within (0, 1]")


def _block(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, padding=1), nn.BatchNorm2d(cout), nn.ReLU(inplace=True),
                         nn.Conv2d(cout, cout, 3, padding=1), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class ForegroundNet(nn.Module):
    """A two-level U-Net: (B, 3, H, W) float in [0, 1] -> (B, 1, H, W) logits (H, W multiples of 4)."""

    def __init__(self, channels: int = 16) -> None:
        super().__init__()
        c = channels
        self.enc1, self.enc2, self.mid = _block(3, c), _block(c, 2 * c), _block(2 * c, 4 * c)
        self.up2, self.dec2 = nn.ConvTranspose2d(4 * c, 2 * c, 2, stride=2), _block(4 * c, 2 * c)
        self.up1, self.dec1 = nn.ConvTranspose2d(2 * c, c, 2, stride=2), _block(2 * c, c)
        self.head = nn.Conv2d(c, 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = torch.sqrt(x.clamp_min(0.0) + 1e-6)  # stretch the dark end, where the hard pixels are
        e1 = self.enc1(x)
        e2 = self.enc2(F.max_pool2d(e1, 2))
        m = self.mid(F.max_pool2d(e2, 2))
        d2 = self.dec2(torch.cat([self.up2(m), e2], dim=1))
        d1 = self.dec1(torch.cat([self.up1(d2), e1], dim=1))
        return self.head(d1)


class _CpuSettings:
    """Context manager for CPU work on the network: torch's intra-op threads, and flushing
    denormal floats to zero (restored to torch's default, off, after).

    Mostly-black inputs give tiny gradients whose squares in Adam are denormal; without flushing,
    training stalls at 10-20x its normal step time once they appear.
    """

    def __init__(self, threads: int | None) -> None:
        self.threads, self.saved = threads, torch.get_num_threads()

    def __enter__(self) -> None:
        if self.threads:
            torch.set_num_threads(self.threads)
        torch.set_flush_denormal(True)

    def __exit__(self, *exc: object) -> None:
        torch.set_flush_denormal(False)
        torch.set_num_threads(self.saved)


@dataclass
class ForegroundCNN:
    """A trained :class:`ForegroundNet` with its config; :meth:`predict` gives masks.

    Attributes:
        net: The network (in eval mode).
        config: How it was trained.
        train_time: Wall-clock training time, s.
        losses: Training loss per iteration.
        cleanup: Clean-up applied to the thresholded probabilities (components, not threshold).
    """

    net: ForegroundNet
    config: CNNConfig
    train_time: float = 0.0
    losses: list[float] = field(default_factory=list)
    cleanup: ThresholdConfig = field(default_factory=ThresholdConfig)

    @torch.no_grad()
    def probabilities(self, rgb: np.ndarray) -> np.ndarray:
        """(H, W) float32 foreground probability of an (H, W, 3) uint8 image."""
        rgb = _check_rgb(rgb)
        x = _network_input(rgb, self.config.max_size)
        h, w = x.shape[-2:]
        padded = F.pad(x[None], (0, -w % 4, 0, -h % 4), mode="replicate")
        with _CpuSettings(self.config.threads):
            logits = self.net(padded)[..., :h, :w]
            if (h, w) != rgb.shape[:2]:
                logits = F.interpolate(logits, size=rgb.shape[:2], mode="bilinear", align_corners=False)
        return torch.sigmoid(logits)[0, 0].numpy()

    def predict(self, rgb: np.ndarray) -> np.ndarray:
        """(H, W) bool foreground mask of an (H, W, 3) uint8 image."""
        return clean_mask(self.probabilities(rgb) > 0.5, self.cleanup)


def _working_size(shape: tuple[int, ...], max_size: int) -> tuple[int, int]:
    """(width, height) an image of ``shape`` is processed at: shrunk so its longer side <= max_size."""
    h, w = shape[:2]
    scale = min(1.0, max_size / max(h, w))
    return max(1, round(w * scale)), max(1, round(h * scale))


def _network_input(rgb: np.ndarray, max_size: int) -> torch.Tensor:
    size = _working_size(rgb.shape, max_size)
    if size != (rgb.shape[1], rgb.shape[0]):
        rgb = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
    return _to_tensor(rgb)


def _to_tensor(rgb: np.ndarray) -> torch.Tensor:
    """(H, W, 3) uint8 -> (3, H, W) float32 in [0, 1]."""
    return torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1))).float().div_(255.0)


def _smooth_field(gen: torch.Generator, batch: int, size: int, lo: float, hi: float) -> torch.Tensor:
    """(B, 1, S, S) smooth random factors in [lo, hi]: a 3x3 grid upsampled bicubically."""
    coarse = torch.rand((batch, 1, 3, 3), generator=gen)
    field = F.interpolate(coarse, size=(size, size), mode="bicubic", align_corners=True).clamp(0, 1)
    scale = torch.rand((batch, 1, 1, 1), generator=gen)  # how dark this sample gets overall
    return lo + (hi - lo) * (1.0 - scale * (1.0 - field))


def _crops(gen: torch.Generator, xs: list[torch.Tensor], ys: list[torch.Tensor], batch: int,
           size: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, 3, S, S) image crops and (B, 1, S, S) label crops at random images and places."""
    picks = torch.randint(0, len(xs), (batch,), generator=gen).tolist()
    out_x, out_y = [], []
    for k in picks:
        h, w = xs[k].shape[-2:]
        r = int(torch.randint(0, h - size + 1, (), generator=gen))
        c = int(torch.randint(0, w - size + 1, (), generator=gen))
        out_x.append(xs[k][:, r:r + size, c:c + size])
        out_y.append(ys[k][:, r:r + size, c:c + size])
    return torch.stack(out_x), torch.stack(out_y)


def _augment(gen: torch.Generator, x: torch.Tensor, y: torch.Tensor,
             darken: tuple[float, float]) -> tuple[torch.Tensor, torch.Tensor]:
    """Random flips, 90-degree turns and darkening of the labelled object region."""
    if torch.rand((), generator=gen) < 0.5:
        x, y = x.flip(-1), y.flip(-1)
    if torch.rand((), generator=gen) < 0.5:
        x, y = x.flip(-2), y.flip(-2)
    k = int(torch.randint(0, 4, (), generator=gen))
    x, y = torch.rot90(x, k, (-2, -1)), torch.rot90(y, k, (-2, -1))
    lo, hi = darken
    if lo < 1.0:
        factor = _smooth_field(gen, x.shape[0], x.shape[-1], lo, hi)
        x = torch.where(y > 0.5, x * factor, x)
    return x, y


def _one_cycle(step: int, total: int, peak: float, warmup: float = 0.15) -> float:
    """Learning rate at ``step``: linear warm-up to ``peak``, then cosine decay to 1 % of it."""
    ramp = max(1, int(total * warmup))
    if step < ramp:
        return peak * (0.1 + 0.9 * step / ramp)
    t = (step - ramp) / max(1, total - ramp)
    return peak * (0.01 + 0.99 * 0.5 * (1.0 + math.cos(math.pi * t)))


def train_foreground_cnn(images: Sequence[np.ndarray], labels: Sequence[np.ndarray],
                         config: CNNConfig | None = None, *, progress: bool = False) -> ForegroundCNN:
    """Train a :class:`ForegroundNet` on images and (noisy) masks, e.g. the threshold masks.

    Args:
        images: (H, W, 3) uint8 RGB images (sizes may differ; larger than ``max_size`` are shrunk).
        labels: (H, W) bool masks, one per image.
        config: Network and training settings.
        progress: Show a tqdm progress bar.

    Deterministic given ``config.seed`` (on the CPU).
    """
    config = config or CNNConfig()
    if len(images) == 0 or len(images) != len(labels):
        raise InvalidArgumentError(f"need as many labels as images (>= 1), got {len(images)} images and "
                                   f"{len(labels)} labels")
    xs, ys = [], []
    for k, (image, label) in enumerate(zip(images, labels)):
        if np.shape(label) != np.shape(image)[:2]:
            raise InvalidArgumentError(f"label {k} has shape {np.shape(label)}, its image {np.shape(image)}")
        x = _network_input(_check_rgb(image), config.max_size)
        y = cv2.resize(np.asarray(label, np.uint8), (x.shape[2], x.shape[1]), interpolation=cv2.INTER_NEAREST)
        pad = (max(0, config.crop_size - x.shape[1]), max(0, config.crop_size - x.shape[2]))
        xs.append(F.pad(x, (0, pad[1], 0, pad[0])))  # images smaller than a crop get a black margin
        ys.append(F.pad(torch.from_numpy(y).float()[None], (0, pad[1], 0, pad[0])))
    gen = torch.Generator().manual_seed(config.seed)
    t0 = time.perf_counter()
    with _CpuSettings(config.threads):
        torch.manual_seed(config.seed)  # nn.Module initialisation draws from torch's default generator
        net = ForegroundNet(config.channels)
        # torch.optim after a render is safe: import pilepick loads triton's LLVM before any GL context.
        adam = torch.optim.Adam(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
        losses = []
        net.train()
        for step in tqdm(range(config.iterations), desc="foreground cnn", unit="it", disable=not progress):
            x, y = _crops(gen, xs, ys, config.batch_size, config.crop_size)
            x, y = _augment(gen, x, y, config.darken)
            # Unweighted, so that p > 0.5 is the calibrated cut-off (a foreground weight grows the masks).
            loss = F.binary_cross_entropy_with_logits(net(x), y)
            net.zero_grad(set_to_none=True)
            loss.backward()
            for group in adam.param_groups:
                group["lr"] = _one_cycle(step, config.iterations, config.lr)
            adam.step()
            losses.append(float(loss.detach()))
        net.eval()
    return ForegroundCNN(net=net, config=config, train_time=time.perf_counter() - t0, losses=losses)


# --- running on images -----------------------------------------------------------------------


def extract_masks(images: Sequence[np.ndarray], method: str = "cnn", *,
                  threshold: ThresholdConfig | None = None, cnn: CNNConfig | None = None,
                  progress: bool = False) -> list[np.ndarray]:
    """Foreground masks of images on a dark background: (H, W) bool, one per image.

    ``method`` "threshold" thresholds each image; "cnn" thresholds them all, trains the network
    on those masks (as the paper does) and predicts every image with it.
    """
    if method not in METHODS:
        raise InvalidArgumentError(f"unknown mask method {method!r}; expected one of {METHODS}")
    threshold = threshold or ThresholdConfig()
    labels = [threshold_mask(image, threshold) for image in images]
    if method == "threshold":
        return labels
    model = train_foreground_cnn(images, labels, cnn, progress=progress)
    return [model.predict(image) for image in images]


def extract_folder_masks(in_dir: Path | str, out_dir: Path | str, method: str = "cnn", *,
                         threshold: ThresholdConfig | None = None, cnn: CNNConfig | None = None,
                         progress: bool = False) -> list[Path]:
    """Write a mask PNG (0/255) for every image under ``in_dir`` (recursively) into ``out_dir``.

    The mask of ``in_dir/a/b.jpg`` is ``out_dir/a/b.png``. Returns the mask paths.
    """
    root, out = Path(in_dir), Path(out_dir)
    if not root.is_dir():
        raise AssetFileError(f"image folder {str(root)!r} does not exist or is not a folder")
    files = sorted(p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES
                   and out not in p.parents)
    if not files:
        raise AssetFileError(f"image folder {str(root)!r} has no images ({', '.join(IMAGE_SUFFIXES)})")
    masks = extract_masks([read_rgb(f) for f in files], method, threshold=threshold, cnn=cnn, progress=progress)
    paths = []
    for f, mask in zip(files, masks):
        path = out / f.relative_to(root).with_suffix(".png")
        write_mask(path, mask)
        paths.append(path)
    return paths
