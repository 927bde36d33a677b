"""The records of the on-disk annotation format (:mod:`pilepick.data.annotations` reads and writes
them): an image (:class:`ImageRecord`) with its instances (:class:`InstanceRecord`), the object
categories (:class:`Category`), and everything one file holds (:class:`AnnotationSet`).

An instance record is the project's one instance type (:class:`~pilepick.core.instance.Instance`,
visible + occluded masks) with the file's own fields; the file stores amodal + visible masks,
converted at the file boundary (:meth:`InstanceRecord.from_amodal`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pilepick.core.checks import as_binary_mask
from pilepick.core.errors import CorruptFileError, InvalidArgumentError
from pilepick.core.instance import Instance
from pilepick.core.io import read_depth

__all__ = ["AnnotationSet", "Category", "ImageRecord", "InstanceRecord"]


@dataclass(frozen=True, eq=False, kw_only=True)
class InstanceRecord(Instance):
    """One object instance of one image, as an annotation file holds it: an
    :class:`~pilepick.core.instance.Instance` (class id, visible and occluded masks, score; the
    amodal mask derived) with its file-only fields. Build it from the file's amodal + visible
    masks with :meth:`from_amodal`.

    Attributes:
        class_id: id of a :class:`Category` of the set (also readable as ``category_id``).
        visible: ``(H, W) bool`` visible mask.
        occluded: ``(H, W) bool`` hidden part of the silhouette, disjoint from ``visible``.
        score: confidence, for predictions; None (the default here) for ground truth.
        id: annotation id (>= 1, unique in the set); the writer assigns one when None.
        occluded_by: annotation ids of the instances (same image) that occlude this one.
        extra: JSON-serialisable extras stored as top-level annotation keys, e.g.
            ``{"pose": [x, y, z, qw, qx, qy, qz], "instance": 3}``. NumPy values are
            written as lists/scalars and read back as such.

    Equality compares masks by value.
    """

    score: float | None = None
    id: int | None = None
    occluded_by: list[int] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_amodal(cls, category_id: int, amodal: np.ndarray, visible: np.ndarray,
                    **fields: Any) -> InstanceRecord:
        """The record of the file's convention: ``(H, W)`` amodal and visible masks, visible a
        subset of amodal; ``occluded = amodal & ~visible``. ``fields``: score, id, occluded_by, extra.

        Raises:
            InvalidArgumentError: masks that are not binary ``(H, W)`` arrays of one shape, or
                visible pixels outside the amodal mask (besides :class:`Instance`'s checks).
        """
        amodal = as_binary_mask("amodal mask", amodal)
        visible = as_binary_mask("visible mask", visible)
        if amodal.shape != visible.shape:
            raise InvalidArgumentError(
                f"amodal {amodal.shape} and visible {visible.shape} masks must have the same shape")
        outside = int(np.count_nonzero(visible & ~amodal))
        if outside:
            raise InvalidArgumentError(
                f"visible mask has {outside} pixels outside the amodal mask; "
                "expected visible to be a subset of amodal")
        return cls(category_id, visible, amodal & ~visible, **fields)

    @property
    def category_id(self) -> int:
        """The class id under the file's name for it."""
        return self.class_id

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, InstanceRecord):
            return NotImplemented
        return (
            self.class_id == other.class_id
            and self.id == other.id
            and self.occluded_by == other.occluded_by
            and self.score == other.score
            and self.extra == other.extra
            and _masks_equal(self.visible, other.visible)
            and _masks_equal(self.occluded, other.occluded)
        )


@dataclass
class ImageRecord:
    """One image and its instances.

    Attributes:
        file_name: RGB PNG path relative to the JSON file's folder.
        width, height: image size in pixels; every mask is ``(height, width)``.
        instances: the annotated (or predicted) instances.
        id: image id (>= 1, unique in the set); the writer assigns one when None.
        depth_file: 16-bit millimetre depth PNG path relative to the JSON's folder.
        extra: JSON-serialisable extras stored as top-level image keys, e.g.
            ``{"seed": 3, "split": "train", "camera": {...}}``.
    """

    file_name: str
    width: int
    height: int
    instances: list[InstanceRecord] = field(default_factory=list)
    id: int | None = None
    depth_file: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class Category:
    """An object category."""

    id: int
    name: str
    supercategory: str = "object"


@dataclass
class AnnotationSet:
    """Everything one annotation file holds.

    Attributes:
        images: the images, in file order.
        categories: the categories, in file order.
        info: free-form JSON-serialisable metadata.
        root: folder the JSON was read from (image paths are relative to it);
            None for a set built in memory.
    """

    images: list[ImageRecord]
    categories: list[Category]
    info: dict[str, Any] = field(default_factory=dict)
    root: Path | None = None

    def image_path(self, image: ImageRecord) -> Path:
        """Absolute-or-root-relative path of ``image``'s RGB file."""
        return self._resolve(image.file_name)

    def depth_path(self, image: ImageRecord) -> Path | None:
        """Path of ``image``'s depth file, or None when it has none."""
        return None if image.depth_file is None else self._resolve(image.depth_file)

    def read_depth(self, image: ImageRecord) -> np.ndarray | None:
        """``image``'s (H, W) float32 depth in metres, checked against the record's size; None without one.

        Raises:
            AssetFileError: the depth file is missing.
            CorruptFileError: it is not a 16-bit depth PNG, or its size is not the record's.
        """
        path = self.depth_path(image)
        if path is None:
            return None
        depth = read_depth(path)
        if depth.shape != (image.height, image.width):
            raise CorruptFileError(f"depth image {str(path)!r} is {depth.shape[1]}x{depth.shape[0]}, but image "
                                   f"{image.id} ({image.file_name!r}) is {image.width}x{image.height}")
        return depth

    def _resolve(self, relative: str) -> Path:
        if self.root is None:
            raise InvalidArgumentError(
                f"cannot resolve {relative!r}: the annotation set has no root folder"
            )
        return self.root / relative


def _masks_equal(a: Any, b: Any) -> bool:
    return (
        isinstance(a, np.ndarray)
        and isinstance(b, np.ndarray)
        and a.shape == b.shape
        and bool(np.array_equal(a != 0, b != 0))
    )
