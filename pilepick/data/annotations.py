"""The on-disk annotation format: COCO-style JSON with amodal and visible masks, its one writer
(:func:`write_annotations`) and its one reader (:func:`read_annotations`, and
:func:`read_annotation_index` for large sets).

The records it holds are in :mod:`pilepick.data.records`, the masks' RLE codec in
:mod:`pilepick.data.rle`; the RGB and depth images are read and written by
:mod:`pilepick.core.io`. Single scenes, simulated and synthetic datasets and model predictions
all go through this module, and pycocotools reads the files as ordinary COCO instance
annotations (``segmentation`` is the amodal mask).

Layout of the JSON file::

    {"info": {...},
     "images": [{"id", "file_name", "width", "height", "depth_file", **extra}],
     "annotations": [{"id", "image_id", "category_id",
                      "segmentation": amodal RLE, "visible_mask": visible RLE,
                      "bbox": amodal [x, y, w, h], "visible_bbox": [x, y, w, h],
                      "area": amodal pixels, "visible_area": visible pixels,
                      "occlusion_ratio", "occluded_by": [annotation ids],
                      "iscrowd": 0, "score" (predictions only), **extra}],
     "categories": [{"id", "name", "supercategory"}]}

Masks are pycocotools compressed RLE with ``counts`` as a str. ``file_name`` and
``depth_file`` are paths relative to the JSON file's folder. ``bbox``, ``area``,
``visible_bbox``, ``visible_area``, ``occlusion_ratio`` and ``iscrowd`` are derived
on writing and not read back. All writes are atomic: the data goes to a temporary
file in the destination folder, which then replaces the destination.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from pycocotools import mask as mask_utils

from pilepick.core.checks import as_binary_mask
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError
from pilepick.core.io import atomic_write_bytes
from pilepick.data.json_values import is_int, is_int_list, short_repr
from pilepick.data.records import AnnotationSet, Category, ImageRecord, InstanceRecord
from pilepick.data.rle import decode_rle, encode_rle

__all__ = [
    "AnnotationIndex",
    "annotations_from_coco",
    "annotations_to_coco",
    "assign_ids",
    "read_annotation_index",
    "read_annotations",
    "write_annotations",
]

PathLike = str | os.PathLike[str]

# Keys of the format itself (an image's or annotation's ``extra`` may not use them).
_IMAGE_KEYS = frozenset({"id", "file_name", "width", "height", "depth_file"})
_ANNOTATION_KEYS = frozenset(
    {
        "id",
        "image_id",
        "category_id",
        "segmentation",
        "visible_mask",
        "bbox",
        "visible_bbox",
        "area",
        "visible_area",
        "occlusion_ratio",
        "occluded_by",
        "iscrowd",
        "score",
    }
)


# --- writing ---------------------------------------------------------------------------------


def assign_ids(annotations: AnnotationSet) -> AnnotationSet:
    """Copy of ``annotations`` with every None image and annotation id filled in.

    Ids are assigned 1, 2, ... in order, skipping ids already taken. Records
    are shallow copies: masks are shared, not copied.
    """
    taken_images = {im.id for im in annotations.images if im.id is not None}
    taken_instances = {
        inst.id for im in annotations.images for inst in im.instances if inst.id is not None
    }
    next_image = _id_counter(taken_images)
    next_instance = _id_counter(taken_instances)
    images = []
    for image in annotations.images:
        instances = [
            replace(inst, id=next(next_instance) if inst.id is None else inst.id)
            for inst in image.instances
        ]
        image_id = next(next_image) if image.id is None else image.id
        images.append(replace(image, id=image_id, instances=instances))
    return replace(annotations, images=images)


def _id_counter(taken: set[Any]) -> Iterator[int]:
    candidate = 1
    while True:
        if candidate not in taken:
            yield candidate
        candidate += 1


def annotations_to_coco(annotations: AnnotationSet) -> dict[str, Any]:
    """Validate ``annotations`` and build the COCO JSON dict (ids assigned where None).

    Usable directly as ``pycocotools.coco.COCO().dataset``.

    Raises:
        InvalidArgumentError: a mask of the wrong shape or dtype, a visible mask
            not inside its amodal mask, duplicate or invalid ids, an unknown
            category or occluder id, a bad score, or non-JSON-serialisable extras.
    """
    if not isinstance(annotations, AnnotationSet):
        raise InvalidArgumentError(
            f"expected an AnnotationSet, got {type(annotations).__name__}"
        )
    categories = _categories_to_coco(annotations.categories)
    category_ids = {c["id"] for c in categories}
    _check_json("info", annotations.info)
    _check_unique_ids(annotations)
    annotations = assign_ids(annotations)
    images: list[dict[str, Any]] = []
    coco_annotations: list[dict[str, Any]] = []
    for index, image in enumerate(annotations.images):
        images.append(_image_to_coco(index, image))
        ids_here = {inst.id for inst in image.instances}
        for k, inst in enumerate(image.instances):
            where = f"images[{index}] ({image.file_name!r}) instance {k} (id {inst.id})"
            coco_annotations.append(
                _instance_to_coco(where, inst, image, category_ids, ids_here)
            )
    return {
        "info": dict(annotations.info),
        "images": images,
        "annotations": coco_annotations,
        "categories": categories,
    }


def write_annotations(path: PathLike, annotations: AnnotationSet) -> None:
    """Validate and atomically write ``annotations`` as COCO JSON to ``path``.

    Creates missing parent folders. On any error the previous file, if any, is
    left untouched. See :func:`annotations_to_coco` for what is validated.
    """
    data = annotations_to_coco(annotations)
    text = json.dumps(data, allow_nan=False, separators=(",", ":"), default=_json_default)
    atomic_write_bytes(Path(path), text.encode("utf-8"))


def _categories_to_coco(categories: list[Category]) -> list[dict[str, Any]]:
    out = []
    seen: set[int] = set()
    for k, cat in enumerate(categories):
        if not isinstance(cat, Category):
            raise InvalidArgumentError(
                f"categories[{k}] is a {type(cat).__name__}, expected Category"
            )
        _check_id(f"categories[{k}].id", cat.id)
        if cat.id in seen:
            raise InvalidArgumentError(f"categories[{k}] repeats category id {cat.id}")
        seen.add(cat.id)
        for name in ("name", "supercategory"):
            value = getattr(cat, name)
            if not isinstance(value, str) or not value:
                raise InvalidArgumentError(
                    f"categories[{k}].{name} must be a non-empty str, got {value!r}"
                )
        out.append({"id": int(cat.id), "name": cat.name, "supercategory": cat.supercategory})
    return out


def _check_unique_ids(annotations: AnnotationSet) -> None:
    image_ids: set[int] = set()
    instance_ids: set[int] = set()
    for index, image in enumerate(annotations.images):
        if not isinstance(image, ImageRecord):
            raise InvalidArgumentError(
                f"images[{index}] is a {type(image).__name__}, expected ImageRecord"
            )
        if image.id is not None:
            _check_id(f"images[{index}].id", image.id)
            if image.id in image_ids:
                raise InvalidArgumentError(f"images[{index}] repeats image id {image.id}")
            image_ids.add(image.id)
        for k, inst in enumerate(image.instances):
            if not isinstance(inst, InstanceRecord):
                raise InvalidArgumentError(
                    f"images[{index}] instance {k} is a {type(inst).__name__}, "
                    "expected InstanceRecord"
                )
            if inst.id is not None:
                _check_id(f"images[{index}] instance {k} id", inst.id)
                if inst.id in instance_ids:
                    raise InvalidArgumentError(
                        f"images[{index}] instance {k} repeats annotation id {inst.id}"
                    )
                instance_ids.add(inst.id)


def _image_to_coco(index: int, image: ImageRecord) -> dict[str, Any]:
    where = f"images[{index}]"
    if not isinstance(image.file_name, str) or not image.file_name:
        raise InvalidArgumentError(
            f"{where}.file_name must be a non-empty str, got {image.file_name!r}"
        )
    for name in ("width", "height"):
        value = getattr(image, name)
        if not is_int(value) or value < 1:
            raise InvalidArgumentError(f"{where}.{name} must be a positive int, got {value!r}")
    depth_ok = isinstance(image.depth_file, str) and bool(image.depth_file)
    if image.depth_file is not None and not depth_ok:
        raise InvalidArgumentError(
            f"{where}.depth_file must be None or a non-empty str, got {image.depth_file!r}"
        )
    _check_extra(where, image.extra, _IMAGE_KEYS)
    return {
        "id": int(image.id),  # type: ignore[arg-type]  # assigned by assign_ids
        "file_name": image.file_name,
        "width": int(image.width),
        "height": int(image.height),
        "depth_file": image.depth_file,
        **image.extra,
    }


def _instance_to_coco(
    where: str,
    inst: InstanceRecord,
    image: ImageRecord,
    category_ids: set[int],
    ids_here: set[int | None],
) -> dict[str, Any]:
    if not is_int(inst.category_id) or inst.category_id not in category_ids:
        raise InvalidArgumentError(
            f"{where} has category_id {inst.category_id!r}, expected one of {sorted(category_ids)}"
        )
    shape = (image.height, image.width)
    # The file boundary: the record's visible + occluded masks become the format's amodal + visible.
    amodal = _instance_mask(where, "amodal", inst.amodal, shape)
    visible = _instance_mask(where, "visible", inst.visible, shape)
    occluded_by = _check_occluded_by(where, inst, ids_here)
    amodal_rle = encode_rle(amodal)
    visible_rle = encode_rle(visible)
    amodal_area = int(np.count_nonzero(amodal))
    visible_area = int(np.count_nonzero(visible))
    out: dict[str, Any] = {
        "id": int(inst.id),  # type: ignore[arg-type]  # assigned by assign_ids
        "image_id": int(image.id),  # type: ignore[arg-type]
        "category_id": int(inst.category_id),
        "segmentation": amodal_rle,
        "visible_mask": visible_rle,
        "bbox": _bbox(amodal_rle),
        "visible_bbox": _bbox(visible_rle),
        "area": amodal_area,
        "visible_area": visible_area,
        "occlusion_ratio": (amodal_area - visible_area) / amodal_area if amodal_area else 0.0,
        "occluded_by": occluded_by,
        "iscrowd": 0,
    }
    if inst.score is not None:
        out["score"] = _check_score(where, inst.score)
    _check_extra(where, inst.extra, _ANNOTATION_KEYS)
    out.update(inst.extra)
    return out


def _instance_mask(where: str, name: str, mask: Any, shape: tuple[int, int]) -> np.ndarray:
    if not isinstance(mask, np.ndarray):
        raise InvalidArgumentError(
            f"{where}: {name} mask must be a numpy array, got {type(mask).__name__}"
        )
    if mask.shape != shape:
        raise InvalidArgumentError(
            f"{where}: {name} mask has shape {mask.shape}, "
            f"expected the image's (height, width) {shape}"
        )
    try:
        return as_binary_mask(f"{name} mask", mask)
    except InvalidArgumentError as err:
        raise InvalidArgumentError(f"{where}: {err}") from None


def _check_occluded_by(where: str, inst: InstanceRecord, ids_here: set[int | None]) -> list[int]:
    if not is_int_list(inst.occluded_by):
        raise InvalidArgumentError(
            f"{where}: occluded_by must be a list of ints, got {inst.occluded_by!r}"
        )
    occluded_by = [int(j) for j in inst.occluded_by]
    for j in occluded_by:
        if j == inst.id:
            raise InvalidArgumentError(f"{where}: occluded_by contains its own id {j}")
        if j not in ids_here:
            raise InvalidArgumentError(
                f"{where}: occluded_by id {j} is not an annotation of the same image"
            )
    if len(set(occluded_by)) != len(occluded_by):
        raise InvalidArgumentError(f"{where}: occluded_by repeats ids: {occluded_by}")
    return occluded_by


def _check_score(where: str, score: Any) -> float:
    is_number = isinstance(score, (int, float, np.integer, np.floating))
    if isinstance(score, (bool, np.bool_)) or not is_number:
        raise InvalidArgumentError(f"{where}: score must be a number or None, got {score!r}")
    if not math.isfinite(float(score)):
        raise InvalidArgumentError(f"{where}: score must be finite, got {score!r}")
    return float(score)


def _check_extra(where: str, extra: Any, reserved: frozenset[str]) -> None:
    if not isinstance(extra, dict):
        raise InvalidArgumentError(f"{where}: extra must be a dict, got {type(extra).__name__}")
    for key in extra:
        if not isinstance(key, str):
            raise InvalidArgumentError(f"{where}: extra key {key!r} is not a str")
        if key in reserved:
            raise InvalidArgumentError(
                f"{where}: extra key {key!r} collides with a reserved key of the format"
            )
    _check_json(f"{where} extra", extra)


def _check_json(where: str, value: Any) -> None:
    if not isinstance(value, dict):
        raise InvalidArgumentError(f"{where} must be a dict, got {type(value).__name__}")
    try:
        json.dumps(value, allow_nan=False, default=_json_default)
    except (TypeError, ValueError) as err:
        raise InvalidArgumentError(f"{where} is not JSON-serialisable: {err}") from None


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} value {value!r} is not JSON serialisable")


def _bbox(rle: dict[str, Any]) -> list[float]:
    return [float(v) for v in mask_utils.toBbox(rle)]


# --- reading ---------------------------------------------------------------------------------


def read_annotations(path: PathLike) -> AnnotationSet:
    """Read an annotation file written by :func:`write_annotations`.

    ``root`` of the result is the (resolved) folder holding the file.

    Raises:
        AssetFileError: the file does not exist.
        CorruptFileError: invalid JSON, a missing key, a wrong type, a malformed
            mask, a visible mask outside its amodal mask, duplicate ids, or an
            unknown image, category or occluder id; the message names the file
            and the offending entry.
    """
    return _read(path, keep_instances=True).annotations


def read_annotation_index(path: PathLike) -> AnnotationIndex:
    """Read and validate an annotation file as :func:`read_annotations` does, but keep each image's
    masks as the file's RLE, to be decoded per image by :meth:`AnnotationIndex.record`.

    Raises:
        AssetFileError, CorruptFileError: as :func:`read_annotations`.
    """
    return _read(path, keep_instances=False)


@dataclass
class AnnotationIndex:
    """An annotation file, validated in full, whose instances are decoded per image on request.

    What a large training set needs: decoded, the masks of a 10-object pile at 320 x 240 take
    about 1.5 MB, so 10,000 piles need 15 GB; as the file's RLE, a few kilobytes a pile.

    Attributes:
        annotations: the file's images (their ``instances`` left empty), categories, info and root.
    """

    annotations: AnnotationSet
    entries: list[list[tuple[int, dict[str, Any]]]]  # per image: (position in the file's list, entry)

    def __len__(self) -> int:
        return len(self.annotations.images)

    def record(self, index: int) -> ImageRecord:
        """Image ``index`` (as in ``annotations.images``) with its instances, masks decoded."""
        image = self.annotations.images[index]
        category_ids = {c.id for c in self.annotations.categories}
        instances = [_instance_from_coco(f"annotations[{k}]", ann, image, category_ids)
                     for k, ann in self.entries[index]]
        return replace(image, instances=instances)


def _read(path: PathLike, keep_instances: bool) -> AnnotationIndex:
    path = Path(path)
    if not path.is_file():
        raise AssetFileError(f"annotation file {str(path)!r} does not exist (or is not a file)")
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CorruptFileError(f"annotation file {str(path)!r} is not valid JSON: {err}") from None
    try:
        index = _parse(data, keep_instances)
    except CorruptFileError as err:
        raise CorruptFileError(f"annotation file {str(path)!r}: {err}") from None
    index.annotations.root = path.resolve().parent
    return index


def annotations_from_coco(data: Any) -> AnnotationSet:
    """Parse and validate a COCO JSON dict in the pilepick layout (``root`` is None).

    Raises:
        CorruptFileError: as for :func:`read_annotations`, without the file name.
    """
    return _parse(data, keep_instances=True).annotations


def _parse(data: Any, keep_instances: bool) -> AnnotationIndex:
    """Validate every entry of ``data``, one image at a time (so that without ``keep_instances``
    only one image's masks are ever decoded at once)."""
    if not isinstance(data, dict):
        raise CorruptFileError(f"top level is a {type(data).__name__}, expected an object")
    info = data.get("info", {})
    if not isinstance(info, dict):
        raise CorruptFileError(f"'info' is a {type(info).__name__}, expected an object")
    categories = [
        _category_from_coco(k, c) for k, c in enumerate(_list(data, "categories", "top level"))
    ]
    category_ids = {c.id for c in categories}
    if len(category_ids) != len(categories):
        raise CorruptFileError("categories repeat a category id")
    images = [_image_from_coco(k, im) for k, im in enumerate(_list(data, "images", "top level"))]
    position: dict[int, int] = {}
    for k, image in enumerate(images):
        if image.id in position:
            raise CorruptFileError(f"images[{k}] repeats image id {image.id}")
        position[image.id] = k  # type: ignore[index]
    entries: list[list[tuple[int, dict[str, Any]]]] = [[] for _ in images]
    seen_ids: set[int] = set()
    for k, ann in enumerate(_list(data, "annotations", "top level")):
        where = f"annotations[{k}]"
        image = _annotation_image(where, ann, images, position)
        ann_id = _get_id(ann, "id", where)
        if ann_id in seen_ids:
            raise CorruptFileError(f"{where} repeats annotation id {ann_id}")
        seen_ids.add(ann_id)
        entries[position[image.id]].append((k, ann))  # type: ignore[index]
    for image, mine in zip(images, entries):
        image.instances = [_instance_from_coco(f"annotations[{k}]", ann, image, category_ids) for k, ann in mine]
        _check_occluders_exist(image)
        if not keep_instances:
            image.instances = []
    return AnnotationIndex(AnnotationSet(images=images, categories=categories, info=info, root=None), entries)


def _category_from_coco(k: int, entry: Any) -> Category:
    where = f"categories[{k}]"
    _object(where, entry)
    supercategory = entry.get("supercategory", "object")
    if not isinstance(supercategory, str):
        _type_error(where, "supercategory", "a str", supercategory)
    return Category(
        id=_get_id(entry, "id", where),
        name=_get(entry, "name", str, where),
        supercategory=supercategory,
    )


def _image_from_coco(k: int, entry: Any) -> ImageRecord:
    where = f"images[{k}]"
    _object(where, entry)
    width = _get_id(entry, "width", where)
    height = _get_id(entry, "height", where)
    depth_file = entry.get("depth_file")
    if depth_file is not None and not isinstance(depth_file, str):
        _type_error(where, "depth_file", "a str or null", depth_file)
    return ImageRecord(
        file_name=_get(entry, "file_name", str, where),
        width=width,
        height=height,
        instances=[],
        id=_get_id(entry, "id", where),
        depth_file=depth_file,
        extra={key: value for key, value in entry.items() if key not in _IMAGE_KEYS},
    )


def _annotation_image(where: str, ann: Any, images: list[ImageRecord], position: dict[int, int]) -> ImageRecord:
    _object(where, ann)
    image_id = _get_id(ann, "image_id", where)
    if image_id not in position:
        raise CorruptFileError(
            f"{where} has image_id {image_id}, which is not an image of the file"
        )
    return images[position[image_id]]


def _instance_from_coco(
    where: str, ann: dict[str, Any], image: ImageRecord, category_ids: set[int]
) -> InstanceRecord:
    ann_id = _get_id(ann, "id", where)
    category_id = _get_id(ann, "category_id", where)
    if category_id not in category_ids:
        raise CorruptFileError(
            f"{where} has category_id {category_id}, which is not a category of the file"
        )
    amodal = _mask_from_coco(where, ann, "segmentation", image)
    visible = _mask_from_coco(where, ann, "visible_mask", image)
    outside = int(np.count_nonzero(visible & ~amodal))
    if outside:
        raise CorruptFileError(f"{where} has {outside} visible pixels outside its amodal mask")
    occluded_by = ann.get("occluded_by", [])
    if not isinstance(occluded_by, list) or not all(is_int(j) for j in occluded_by):
        _type_error(where, "occluded_by", "a list of ints", occluded_by)
    score = ann.get("score")
    if score is not None and (
        not isinstance(score, (int, float)) or isinstance(score, bool) or not math.isfinite(score)
    ):
        _type_error(where, "score", "a finite number or null", score)
    return InstanceRecord.from_amodal(
        category_id,
        amodal,
        visible,
        id=ann_id,
        occluded_by=list(occluded_by),
        score=None if score is None else float(score),
        extra={key: value for key, value in ann.items() if key not in _ANNOTATION_KEYS},
    )


def _mask_from_coco(where: str, ann: dict[str, Any], key: str, image: ImageRecord) -> np.ndarray:
    if key not in ann:
        raise CorruptFileError(f"{where} has no {key!r}")
    try:
        return decode_rle(ann[key], image.height, image.width)
    except InvalidArgumentError as err:
        raise CorruptFileError(f"{where}.{key}: {err}") from None


def _check_occluders_exist(image: ImageRecord) -> None:
    ids = {inst.id for inst in image.instances}
    for inst in image.instances:
        for j in inst.occluded_by:
            if j not in ids or j == inst.id:
                raise CorruptFileError(
                    f"annotation {inst.id} lists occluder {j}, which is not another "
                    f"annotation of image {image.id}"
                )


def _object(where: str, entry: Any) -> None:
    if not isinstance(entry, dict):
        raise CorruptFileError(f"{where} is a {type(entry).__name__}, expected an object")


def _list(entry: dict[str, Any], key: str, where: str) -> list[Any]:
    return _get(entry, key, list, where)


def _get(entry: dict[str, Any], key: str, kind: type, where: str) -> Any:
    if key not in entry:
        raise CorruptFileError(f"{where} has no {key!r}")
    value = entry[key]
    if not isinstance(value, kind) or isinstance(value, bool) != (kind is bool):
        _type_error(where, key, f"a {kind.__name__}", value)
    return value


def _get_id(entry: dict[str, Any], key: str, where: str) -> int:
    value = _get(entry, key, int, where)
    if value < 1:
        raise CorruptFileError(f"{where}.{key} is {value}, expected a positive int")
    return value


def _type_error(where: str, key: str, expected: str, value: Any) -> Any:
    raise CorruptFileError(f"{where}.{key} is {short_repr(value)}, expected {expected}")


# --- helpers ---------------------------------------------------------------------------------


def _check_id(where: str, value: Any) -> None:
    if not is_int(value) or value < 1:
        raise InvalidArgumentError(f"{where} must be a positive int, got {value!r}")
