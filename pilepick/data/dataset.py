"""torch datasets over pilepick data: any annotation file on disk, and synthesis on the fly.

Both return samples in one format, ready for detection training:

* ``image``: (3, H, W) float32 tensor in [0, 1], RGB; or, from a :class:`PileDataset` with
  ``with_depth=True`` (RGB-D training), (4, H, W): RGB in [0, 1] and the depth in metres
  (camera-frame z, as stored; 0 where the depth is missing), see :func:`rgbd_to_tensor`.
* ``target``: dict with
    - ``boxes``: (N, 4) float32 ``[x0, y0, x1, y1]`` pixel-edge coordinates of the **amodal**
      (whole-object) boxes, as in COCO's ``bbox`` of our files: the paper's model segments the
      visible and occluded regions inside one box per object, so the box covers both;
    - ``labels``: (N,) int64 category ids (0 is background);
    - ``visible_masks``: (N, H, W) uint8 0/1;
    - ``occluded_masks``: (N, H, W) uint8 0/1 (amodal and not visible);
    - ``image_id``: int, the image's id in its annotation file (the stream index + 1 for
      synthesis on the fly).

``collate_fn`` keeps a batch as a tuple of images and a tuple of targets (sizes may differ).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset, IterableDataset, get_worker_info

from pilepick.core.checks import check_threshold
from pilepick.core.io import read_json, read_rgb
from pilepick.data.annotations import read_annotation_index
from pilepick.data.records import AnnotationSet, Category, ImageRecord
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError

__all__ = [
    "Compose",
    "PileDataset",
    "RandomHorizontalFlip",
    "SyntheticPileDataset",
    "Target",
    "collate_fn",
    "hflip",
    "image_to_tensor",
    "jitter_color",
    "read_dataset_info",
    "record_to_target",
    "resolve_annotations",
    "rgbd_to_tensor",
    "split_if_any",
]

ANNOTATIONS_FILE = "annotations.json"
Target = dict[str, Any]
Transform = Callable[[torch.Tensor, Target], tuple[torch.Tensor, Target]]


def resolve_annotations(path: Path | str, split: str | None = None) -> Path:
    """The annotation file meant by ``path`` (a file, a dataset folder or a split folder).

    Args:
        path: ``annotations.json`` itself; a folder holding one; or a dataset folder with split
            subfolders (``DIR/<split>/annotations.json``).
        split: Split subfolder to use; required when ``path`` has only split subfolders.

    Raises:
        AssetFileError: nothing matching exists; the message lists what was looked for.
        InvalidArgumentError: ``split`` given for a file, or needed and missing.
    """
    path = Path(path)
    if path.is_file():
        if split is not None:
            raise InvalidArgumentError(f"split {split!r} given, but {str(path)!r} is an annotation file")
        return path
    if not path.exists():
        raise AssetFileError(f"dataset path {str(path)!r} does not exist")
    if split is not None:
        candidate = path / split / ANNOTATIONS_FILE
        if not candidate.is_file():
            present = sorted(p.name for p in path.iterdir() if (p / ANNOTATIONS_FILE).is_file())
            raise AssetFileError(f"annotation file {str(candidate)!r} does not exist (split {split!r}; "
                                 f"splits in {str(path)!r}: {present or 'none'})")
        return candidate
    if (path / ANNOTATIONS_FILE).is_file():
        return path / ANNOTATIONS_FILE
    splits = sorted(p.name for p in path.iterdir() if (p / ANNOTATIONS_FILE).is_file())
    if splits:
        raise InvalidArgumentError(f"{str(path)!r} holds the splits {splits}; choose one (split=, or --split)")
    raise AssetFileError(f"no annotation file in {str(path)!r}: expected {ANNOTATIONS_FILE} there or in a "
                         "split subfolder")


def split_if_any(path: Path | str, split: str) -> str | None:
    """``split`` when ``path`` is a dataset folder with split subfolders (no annotation file of
    its own), else None: what to pass to :class:`PileDataset` for "this split, if there are splits"."""
    path = Path(path)
    return split if path.is_dir() and not (path / ANNOTATIONS_FILE).is_file() else None


def record_to_target(record: ImageRecord) -> Target:
    """The target dict (see the module docstring) of one :class:`ImageRecord`.

    Instances with an empty amodal mask (nothing of them in the image) are left out: they have no box.
    """
    instances = [inst for inst in record.instances if inst.amodal.any()]
    n, h, w = len(instances), record.height, record.width
    boxes = np.zeros((n, 4), np.float32)
    visible = np.zeros((n, h, w), np.uint8)
    occluded = np.zeros((n, h, w), np.uint8)
    for k, inst in enumerate(instances):
        rows, cols = np.flatnonzero(inst.amodal.any(axis=1)), np.flatnonzero(inst.amodal.any(axis=0))
        boxes[k] = (cols[0], rows[0], cols[-1] + 1, rows[-1] + 1)
        visible[k] = inst.visible
        occluded[k] = inst.occluded
    return {"boxes": torch.from_numpy(boxes),
            "labels": torch.tensor([inst.category_id for inst in instances], dtype=torch.int64),
            "visible_masks": torch.from_numpy(visible), "occluded_masks": torch.from_numpy(occluded),
            "image_id": int(record.id) if record.id is not None else 0}


def image_to_tensor(rgb: np.ndarray) -> torch.Tensor:
    """``(H, W, 3) uint8`` RGB -> ``(3, H, W) float32`` in [0, 1]."""
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        desc = f"shape {rgb.shape} dtype {rgb.dtype}" if isinstance(rgb, np.ndarray) else type(rgb).__name__
        raise InvalidArgumentError(f"rgb must be an (H, W, 3) uint8 array, got {desc}")
    return torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1))).float().div_(255.0)


def rgbd_to_tensor(rgb: np.ndarray, depth: np.ndarray) -> torch.Tensor:
    """``(H, W, 3) uint8`` RGB and ``(H, W) float`` depth (metres) -> ``(4, H, W) float32``: RGB in
    [0, 1], then the depth as given (a missing depth, 0 or non-finite, is left for the model to fill)."""
    image = image_to_tensor(rgb)
    is_float = isinstance(depth, np.ndarray) and np.issubdtype(depth.dtype, np.floating)
    if not is_float or depth.shape != rgb.shape[:2]:
        desc = f"shape {depth.shape} dtype {depth.dtype}" if isinstance(depth, np.ndarray) else type(depth).__name__
        raise InvalidArgumentError(f"depth must be an {rgb.shape[:2]} float array in metres (the image's "
                                   f"height and width), got {desc}")
    return torch.cat([image, torch.from_numpy(depth.astype(np.float32))[None]])


class PileDataset(Dataset):
    """Any pilepick dataset on disk (sim splits, synthetic images, single scenes) as a torch Dataset.

    Args:
        root_or_annotations_json: An annotation file, or a folder (see :func:`resolve_annotations`).
        split: Split subfolder (``train``, ``val``, ``test``) of a dataset folder.
        transforms: Callable ``(image, target) -> (image, target)`` applied to each sample,
            e.g. :class:`RandomHorizontalFlip`.
        with_depth: samples are ``(4, H, W)`` RGB-D images (:func:`rgbd_to_tensor`); every image
            must have a depth file (a dataset built with ``--no-depth`` raises AssetFileError).

    The annotation file is read (and validated) at construction; images are read, and masks
    decoded from the file's RLE, per sample (:class:`~pilepick.data.annotations.AnnotationIndex`), so a
    dataset costs a few kilobytes of memory a pile, not the 1.5 MB of its decoded masks.
    ``annotations`` holds the images without their instances (paths, sizes, extras); use
    :meth:`record` for an image with its instances. Errors name the offending file:
    AssetFileError for a missing one, CorruptFileError for one that cannot be parsed or does not
    match its record.
    """

    def __init__(self, root_or_annotations_json: Path | str, split: str | None = None,
                 transforms: Transform | None = None, with_depth: bool = False) -> None:
        self.path = resolve_annotations(root_or_annotations_json, split)
        self._index = read_annotation_index(self.path)
        self.annotations: AnnotationSet = self._index.annotations  # images without their instances
        if self.annotations.info.get("kind") == "sim":  # a split of `pilepick dataset sim`: only when complete
            from pilepick.data.sim_dataset import check_complete

            check_complete(self.path)
        self.transforms = transforms
        self.split = split
        self.with_depth = with_depth
        if with_depth:
            for record in self.annotations.images:
                self._check_has_depth(record)

    @property
    def categories(self) -> list[Category]:
        return self.annotations.categories

    @property
    def class_names(self) -> dict[int, str]:
        """Category id -> name."""
        return {c.id: c.name for c in self.annotations.categories}

    def __len__(self) -> int:
        return len(self.annotations.images)

    def record(self, index: int) -> ImageRecord:
        """The :class:`ImageRecord` of sample ``index`` with its instances (masks as bool arrays,
        decoded on each call)."""
        return self._index.record(self._position(index))

    def _position(self, index: int) -> int:
        if not -len(self) <= index < len(self):
            raise IndexError(f"sample index {index} out of range for {len(self)} images in {str(self.path)!r}")
        return index % len(self)

    def _header(self, index: int) -> ImageRecord:
        """Sample ``index``'s record without its instances (file names, size)."""
        return self.annotations.images[self._position(index)]

    def rgb(self, index: int) -> np.ndarray:
        """(H, W, 3) uint8 image of sample ``index``, checked against its record's size."""
        record = self._header(index)
        path = self.annotations.image_path(record)
        rgb = read_rgb(path)
        if rgb.shape[:2] != (record.height, record.width):
            raise CorruptFileError(f"image {str(path)!r} is {rgb.shape[1]}x{rgb.shape[0]}, but {str(self.path)!r} "
                                   f"says {record.width}x{record.height}")
        return rgb

    def depth(self, index: int) -> np.ndarray | None:
        """(H, W) float32 depth (metres) of sample ``index``, checked against its record's size; None without."""
        return self.annotations.read_depth(self._header(index))

    def image(self, index: int, with_depth: bool | None = None) -> torch.Tensor:
        """Sample ``index``'s ``(3, H, W)`` RGB tensor or, ``with_depth`` (default: the dataset's),
        its ``(4, H, W)`` RGB-D tensor; AssetFileError naming the dataset when it has no depth."""
        rgb = self.rgb(index)
        if not (self.with_depth if with_depth is None else with_depth):
            return image_to_tensor(rgb)
        self._check_has_depth(self._header(index))
        depth = self.depth(index)
        assert depth is not None
        return rgbd_to_tensor(rgb, depth)

    def _check_has_depth(self, record: ImageRecord) -> None:
        if record.depth_file is None:
            raise AssetFileError(
                f"dataset {str(self.path)!r} has no depth image for {record.file_name!r} (it was built without "
                "depth, e.g. `pilepick dataset sim --no-depth`, or by 2D synthesis); RGB-D input needs one per "
                "image: build the dataset with `pilepick dataset sim` without --no-depth")

    def __getitem__(self, index: int) -> tuple[torch.Tensor, Target]:
        image, target = self.image(index), record_to_target(self.record(index))
        if self.transforms is not None:
            image, target = self.transforms(image, target)
        return image, target


def collate_fn(batch: Sequence[tuple[torch.Tensor, Target]]) -> tuple[tuple[torch.Tensor, ...], tuple[Target, ...]]:
    """Batch of (image, target) pairs -> (images, targets), tuples of the per-sample items."""
    images, targets = zip(*batch) if batch else ((), ())
    return tuple(images), tuple(targets)


# --- transforms ------------------------------------------------------------------------------


class Compose:
    """Apply transforms ``(image, target) -> (image, target)`` in order."""

    def __init__(self, transforms: Sequence[Transform]) -> None:
        self.transforms = list(transforms)

    def __call__(self, image: torch.Tensor, target: Target) -> tuple[torch.Tensor, Target]:
        for t in self.transforms:
            image, target = t(image, target)
        return image, target


class RandomHorizontalFlip:
    """Mirror the image, boxes and masks left-right with probability ``p``.

    Draws come from a ``torch.Generator`` seeded with ``seed`` and, in a DataLoader worker, the
    worker's id, so that workers do not repeat each other's flips; the sequence of flips in a
    process is deterministic given the seed.
    """

    def __init__(self, p: float = 0.5, seed: int = 0) -> None:
        if not 0.0 <= p <= 1.0:
            raise InvalidArgumentError(f"flip probability {p} must be in [0, 1]")
        self.p, self.seed = p, seed
        self._generator: torch.Generator | None = None
        self._worker: int | None = None

    def _gen(self) -> torch.Generator:
        info = get_worker_info()
        worker = -1 if info is None else info.id
        if self._generator is None or worker != self._worker:
            self._worker = worker
            state = np.random.SeedSequence([self.seed, worker + 1]).generate_state(1, np.uint64)[0]
            self._generator = torch.Generator().manual_seed(int(state) >> 1)
        return self._generator

    def __call__(self, image: torch.Tensor, target: Target) -> tuple[torch.Tensor, Target]:
        if float(torch.rand((), generator=self._gen())) >= self.p:
            return image, target
        return hflip(image, target)


def hflip(image: torch.Tensor, target: Target) -> tuple[torch.Tensor, Target]:
    """Mirror a sample left-right: the ``(C, H, W)`` image (every channel: RGB and any depth),
    its boxes and its masks."""
    width = image.shape[-1]
    target = dict(target)
    boxes = target["boxes"].clone()
    boxes[:, [0, 2]] = width - target["boxes"][:, [2, 0]]
    target["boxes"] = boxes
    for key in ("visible_masks", "occluded_masks"):
        target[key] = target[key].flip(-1)
    return image.flip(-1), target


def keep_seen(target: Target, min_pixels: int) -> Target:
    """The sample's objects with at least ``min_pixels`` visible pixels (its boxes, labels and
    masks; 0 keeps every object, 1 drops the wholly hidden ones, which have an amodal mask but
    nothing in view)."""
    if min_pixels <= 0:
        return target
    keep = target["visible_masks"].flatten(1).sum(1) >= min_pixels
    target = dict(target)
    for key in ("boxes", "labels", "visible_masks", "occluded_masks"):
        target[key] = target[key][keep]
    return target


def jitter_color(image: torch.Tensor, strength: float, rng: np.random.Generator) -> torch.Tensor:
    """Change the brightness, contrast and saturation of a ``(C, H, W)`` float image in [0, 1]
    (the RGB channels; a depth channel is left as it is), each by a factor drawn log-uniformly
    from ``[1 / (1 + strength), 1 + strength]`` with ``rng``, in that order (torchvision's
    ``adjust_*``); the hue is kept, since it tells the objects apart. ``strength`` 0 returns
    ``image`` itself. The masks and boxes of the sample are not affected."""
    strength = check_threshold("color jitter strength", strength)
    if image.ndim != 3 or image.shape[0] not in (3, 4) or not image.is_floating_point():
        raise InvalidArgumentError(
            f"image must be a (3 or 4, H, W) float tensor, got {tuple(image.shape)} {image.dtype}")
    if strength == 0:
        return image
    from torchvision.transforms.v2 import functional as TF  # here only: nothing else in data needs torchvision

    span = np.log1p(strength)
    brightness, contrast, saturation = np.exp(rng.uniform(-span, span, size=3))
    rgb = TF.adjust_brightness(image[:3], float(brightness))
    rgb = TF.adjust_contrast(rgb, float(contrast))
    rgb = TF.adjust_saturation(rgb, float(saturation))
    return torch.cat([rgb, image[3:]]) if image.shape[0] == 4 else rgb


# --- synthesis on the fly --------------------------------------------------------------------


class SyntheticPileDataset(IterableDataset):
    """An endless (or ``length``-long) stream of synthetic piles for on-the-fly training.

    Sample ``i`` is ``synthesizer.image(seed, i)``, so the stream is deterministic given the seed
    and independent of batching. With DataLoader workers, worker ``w`` of ``W`` yields samples
    ``w, w + W, w + 2W, ...``: together the workers produce each index once.

    Args:
        synthesizer: A :class:`pilepick.data.synthesis.Synthesizer` (plain NumPy state, so it
            pickles into worker processes).
        seed: Stream seed.
        transforms: As for :class:`PileDataset`.
        length: Number of samples, or None for an endless stream.
    """

    def __init__(self, synthesizer: Any, seed: int = 0, transforms: Transform | None = None,
                 length: int | None = None) -> None:
        if length is not None and length < 0:
            raise InvalidArgumentError(f"length {length} must be >= 0 or None")
        self.synthesizer, self.seed, self.transforms, self.length = synthesizer, seed, transforms, length

    @property
    def categories(self) -> list[Category]:
        return self.synthesizer.categories

    def sample(self, index: int) -> tuple[torch.Tensor, Target]:
        """Sample ``index`` of the stream."""
        image = self.synthesizer.image(self.seed, index)
        record = self.synthesizer.to_record(image, image_id=index + 1)
        tensor, target = image_to_tensor(image.rgb), record_to_target(record)
        if self.transforms is not None:
            tensor, target = self.transforms(tensor, target)
        return tensor, target

    def describe(self) -> dict[str, Any]:
        """JSON description of the stream (for training records)."""
        synth = self.synthesizer
        return {"kind": "synthetic", "seed": self.seed, "length": self.length,
                "synth_config": json.loads(json.dumps(asdict(synth.config), default=str)),
                "categories": [c.name for c in synth.categories]}

    def __iter__(self) -> Iterator[tuple[torch.Tensor, Target]]:
        info = get_worker_info()
        index, step = (0, 1) if info is None else (info.id, info.num_workers)
        while self.length is None or index < self.length:
            yield self.sample(index)
            index += step


def read_dataset_info(root: Path | str) -> dict[str, Any]:
    """The ``dataset.json`` of a dataset folder (sim or synthetic), or {} when it has none."""
    path = Path(root) / "dataset.json"
    if not path.is_file():
        return {}
    return read_json(path, f"dataset file {str(path)!r}", dict, "a JSON object")
