"""Object classes by id, as both wings know them: the catalog's and a model's.

A class set is a mapping from class id (>= 1; 0 is background) to name. Its fingerprint
identifies it in file metadata and error messages; :func:`class_mismatches` says whether a model
trained on one set reads another set's ids correctly.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping

__all__ = ["class_fingerprint", "class_mismatches", "describe_classes", "normalise_classes"]


def normalise_classes(classes: Mapping[int | str, str]) -> dict[int, str]:
    """``{id: name}`` with int ids in increasing order (JSON metadata stores the ids as strings)."""
    return {int(k): str(v) for k, v in sorted(classes.items(), key=lambda kv: int(kv[0]))}


def class_fingerprint(classes: Mapping[int | str, str]) -> str:
    """First 16 hex digits of the sha256 of the ``[id, name]`` pairs in id order."""
    pairs = [[k, v] for k, v in normalise_classes(classes).items()]
    return hashlib.sha256(json.dumps(pairs).encode("utf-8")).hexdigest()[:16]


def class_mismatches(model: Mapping[int | str, str], world: Mapping[int | str, str]) -> list[str]:
    """The model's class ids that ``world`` names differently or lacks, as ``"id: a != b"``.

    Empty when every class the model knows has the same name in ``world`` (``world`` may have
    more classes, which the model then never detects).
    """
    model, world = normalise_classes(model), normalise_classes(world)
    return [f"{k}: {name!r} != {world[k]!r}" if k in world else f"{k}: {name!r} missing"
            for k, name in model.items() if world.get(k) != name]


def describe_classes(classes: Mapping[int | str, str], source: str) -> str:
    """``"SOURCE (N classes, fingerprint F)"`` for messages."""
    return f"{source} ({len(classes)} classes, fingerprint {class_fingerprint(classes)})"
