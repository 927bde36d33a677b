"""Any model's predictions as a COCO results-style JSON file, read back for scoring.

``pilepick eval --predictions FILE --data DIR`` scores a file of this format with the same
metric as our own models, so any segmenter (another framework, another paper's code) can be
compared on this project's test splits.

**Format.** A JSON list, one entry per detection (the COCO "results" layout, with two masks):

.. code-block:: json

    [{"image_id": 1, "category_id": 7, "score": 0.93,
      "visible_mask": {"size": [240, 320], "counts": "..."},
      "occluded_mask": {"size": [240, 320], "counts": "..."}}]

* ``image_id``: the ``id`` of the image in the dataset's ``annotations.json`` (a split's
  images are numbered there; ``pilepick eval --weights W --save-predictions FILE`` writes them).
* ``category_id``: a category ``id`` of that annotation file (the catalog class id).
* ``score``: the detection's confidence, a number in [0, 1] (PQ counts detections with
  ``score >= score_threshold`` (``--settings score_threshold=T``), itself in [0, 1]; AP uses them all).
* ``visible_mask``, ``occluded_mask``: COCO RLE (``size`` ``[H, W]`` of the image; ``counts``
  compressed string or a list of run lengths), disjoint: a pixel is visible, occluded or neither.

Images without an entry count as predicted empty.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pilepick.core.io import atomic_write_bytes
from pilepick.data.rle import decode_rle, encode_rle
from pilepick.data.dataset import PileDataset
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError
from pilepick.segment.evaluation import ImagePredictions
from pilepick.core.instance import Instance
from pilepick.segment.metrics import instances_from_records

__all__ = ["REQUIRED_KEYS", "predictions_to_results", "read_predictions", "write_predictions"]

#: Keys every entry must have.
REQUIRED_KEYS = ("image_id", "category_id", "score", "visible_mask", "occluded_mask")


def predictions_to_results(images: Sequence[ImagePredictions], image_ids: Sequence[int]) -> list[dict[str, Any]]:
    """The entries of ``images``' predictions, image ``k`` under id ``image_ids[k]``."""
    if len(images) != len(image_ids):
        raise InvalidArgumentError(f"{len(images)} images but {len(image_ids)} image ids")
    return [{"image_id": int(image_id), "category_id": p.class_id, "score": p.score,
             "visible_mask": encode_rle(p.visible), "occluded_mask": encode_rle(p.occluded)}
            for image, image_id in zip(images, image_ids) for p in image.pred]


def write_predictions(path: Path | str, images: Sequence[ImagePredictions], image_ids: Sequence[int]) -> None:
    """Atomically write ``images``' predictions as a results file (see the module docstring)."""
    text = json.dumps(predictions_to_results(images, image_ids))
    atomic_write_bytes(Path(path), (text + "\n").encode("utf-8"))


def read_predictions(path: Path | str, dataset: PileDataset,
                     indices: Sequence[int] | None = None) -> list[ImagePredictions]:
    """Pair a results file with ``dataset``'s ground truth, one item per image (default all).

    Raises:
        AssetFileError: no such file.
        CorruptFileError: not JSON, or not a list of objects.
        InvalidArgumentError: an entry lacks a key, names an image id that is not in
            ``dataset`` (or not among ``indices``) or a category the dataset does not have,
            has a score that is not a number in [0, 1], a mask of another size than its image, or
            overlapping masks.
    """
    path = Path(path)
    if not path.is_file():
        raise AssetFileError(f"predictions file {str(path)!r} does not exist (or is not a file)")
    try:
        entries = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CorruptFileError(f"predictions file {str(path)!r} is not JSON: {err}") from err
    if not isinstance(entries, list):
        raise CorruptFileError(f"predictions file {str(path)!r} holds a {type(entries).__name__}; "
                               "expected a JSON list of detections")
    indices = list(range(len(dataset))) if indices is None else list(indices)
    records = {k: dataset.record(k) for k in indices}
    by_id = {int(r.id): k for k, r in records.items() if r.id is not None}
    known_ids = {int(r.id) for r in dataset.annotations.images if r.id is not None}
    classes = set(dataset.class_names)
    preds: dict[int, list[Instance]] = {k: [] for k in indices}
    for n, entry in enumerate(entries):
        where = f"{str(path)!r} entry {n}"
        index = _entry_image(where, entry, by_id, known_ids)
        if index is None:
            continue  # an image of the dataset outside the evaluated ones
        record = records[index]
        preds[index].append(_entry_instance(where, entry, classes, record.height, record.width))
    return [ImagePredictions(instances_from_records(records[k].instances),
                             sorted(preds[k], key=lambda p: -p.score)) for k in indices]


def _entry_image(where: str, entry: Any, by_id: dict[int, int], known_ids: set[int]) -> int | None:
    if not isinstance(entry, dict):
        raise CorruptFileError(f"{where} is a {type(entry).__name__}; expected a JSON object")
    missing = [k for k in REQUIRED_KEYS if k not in entry]
    if missing:
        raise InvalidArgumentError(f"{where} lacks {missing}; every entry needs {list(REQUIRED_KEYS)}")
    image_id = entry["image_id"]
    if isinstance(image_id, bool) or not isinstance(image_id, int) or image_id not in known_ids:
        raise InvalidArgumentError(f"{where}: image_id {image_id!r} is not an image of the dataset "
                                   f"(its ids: {min(known_ids, default=None)} ... {max(known_ids, default=None)})")
    return by_id.get(image_id)


def _entry_instance(where: str, entry: dict[str, Any], classes: set[int], height: int,
                    width: int) -> Instance:
    class_id = entry["category_id"]
    if isinstance(class_id, bool) or not isinstance(class_id, int) or class_id not in classes:
        raise InvalidArgumentError(f"{where}: category_id {class_id!r} is not a category of the dataset "
                                   f"(expected one of {sorted(classes)})")
    score = entry["score"]
    if isinstance(score, bool) or not isinstance(score, (int, float)) or not 0.0 <= score <= 1.0:  # NaN too
        raise InvalidArgumentError(f"{where}: score {score!r} must be a number in [0, 1] (a confidence, as the "
                                   "score threshold is)")
    masks = []
    for key in ("visible_mask", "occluded_mask"):
        try:
            masks.append(decode_rle(entry[key], height, width))
        except InvalidArgumentError as err:
            raise InvalidArgumentError(f"{where}: {key}: {err} (the image is {width} x {height})") from err
    try:
        return Instance(class_id, masks[0], masks[1], float(score))
    except InvalidArgumentError as err:
        raise InvalidArgumentError(f"{where}: {err}") from err
