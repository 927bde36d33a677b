"""Which object of a pile is the episode's target: one the observation names without ambiguity.

The agent is told only the target's class id, so the target is drawn among the objects whose
class is in the pile once. With duplicates allowed (``EnvConfig.allow_duplicates``) a pile can
hold a class several times; those classes are never the target, and a pile without any class
held once has no target (the env drops it and drops another, see ``EnvConfig.max_pile_tries``).
Without duplicates every class is held once and the draw is the one it always was.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

import numpy as np

from pilepick.core.errors import InvalidArgumentError
from pilepick.sim.ground_truth import InstanceTruth

__all__ = ["choose_target", "unique_classes"]


def unique_classes(class_ids: Sequence[int]) -> set[int]:
    """The class ids held exactly once in ``class_ids`` (one per object of a pile)."""
    return {cid for cid, count in Counter(int(c) for c in class_ids).items() if count == 1}


def choose_target(instances: Sequence[InstanceTruth], rng: np.random.Generator, *, wanted: int | None = None,
                  wanted_label: object = None, difficulty: str = "any",
                  occluded_ratio: float = 0.3) -> int | None:
    """Scene index of the target drawn from ``instances`` (every object of the pile), or None.

    Eligible: an object whose class is held once in the pile; visible (``difficulty="any"``) or
    with an occlusion ratio of at least ``occluded_ratio`` (``"occluded"``); of class ``wanted``
    when given. One is drawn uniformly with ``rng`` (one ``integers`` draw, none when no object
    is eligible).

    Returns None when this pile has no eligible object (the caller may try another pile).

    Raises:
        InvalidArgumentError: ``wanted`` is not in the pile, or is in it more than once
            (``wanted_label`` is how the caller named it, for the message).
    """
    counts = Counter(i.class_id for i in instances)
    if wanted is not None:
        label = wanted if wanted_label is None else wanted_label
        if counts[wanted] == 0:
            raise InvalidArgumentError(f"target {label!r} is not among the pile's classes "
                                       f"{sorted({i.name for i in instances})}")
        if counts[wanted] > 1:
            raise InvalidArgumentError(f"target {label!r} is {counts[wanted]} objects of the pile; the observation "
                                       "names only a class, so the target's class must be in the pile once")
    eligible = [i for i in instances if counts[i.class_id] == 1 and (i.visible.any() or difficulty == "occluded")]
    if difficulty == "occluded":
        eligible = [i for i in eligible if i.amodal.any() and i.occlusion_ratio >= occluded_ratio]
    if wanted is not None:
        eligible = [i for i in eligible if i.class_id == wanted]
    if not eligible:
        return None
    return int(eligible[int(rng.integers(len(eligible)))].index)
