"""Rules that choose one instance of a :class:`~pilepick.perception.base.Perceived`, shared by the
policies: the visible ones, the highest, the largest with no occluder, the target."""

from __future__ import annotations

import numpy as np

from pilepick.perception.base import Perceived
from pilepick.policies.pixels import highest_mask

__all__ = ["highest", "largest_free", "target_instance", "visible_instances"]


def visible_instances(perceived: Perceived) -> list[int]:
    """Indices of the instances with at least one visible pixel, in order."""
    return [k for k, inst in enumerate(perceived.instances) if inst.visible.any()]


def highest(perceived: Perceived, depth: np.ndarray, among: list[int] | None = None) -> int | None:
    """The instance whose top is nearest the camera (highest in the pile), or None."""
    among = visible_instances(perceived) if among is None else among
    best = highest_mask([perceived.instances[k].visible for k in among], depth)
    return None if best is None else among[best]


def largest_free(perceived: Perceived, among: list[int] | None = None) -> int | None:
    """The instance with the most visible pixels among those with no occluder in the perceived
    occlusion graph (among all of them when each has one), or None when none has a visible pixel.

    A dig rule for a target that is not seen: a large object on top of the pile covers the most of
    what lies under it (``python benchmarks/dig_rules.py`` measures how often each rule removes a
    true obstacle of the target).
    """
    area = perceived.status.visible_area
    among = [k for k in (range(len(area)) if among is None else among) if area[k] > 0]
    free = [k for k in among if not perceived.status.occluders(k)] or among
    return max(free, key=lambda k: int(area[k]), default=None)


def target_instance(observation: dict, perceived: Perceived, visible_only: bool = True) -> int | None:
    """The most confident instance of the target class (with visible pixels, unless
    ``visible_only`` is False: an oracle also reports buried objects), or None."""
    found = [k for k in perceived.of_class(int(observation["target"]))
             if perceived.instances[k].visible.any() or not visible_only]
    return found[0] if found else None
