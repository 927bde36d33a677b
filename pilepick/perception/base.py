"""The interface between seeing and acting: instances with class, score, visible and occluded masks,
and their occlusion status, computed by :func:`pilepick.sim.occlusion.occlusion_status` whether the
masks come from ground truth or from a model.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from pilepick.core.instance import Instance
from pilepick.core.errors import InvalidArgumentError
from pilepick.sim.occlusion import DEFAULT_INTER_THRESHOLD, DEFAULT_OCCLUDED_THRESHOLD, OcclusionStatus, occlusion_status


@dataclass(frozen=True)
class Perceived:
    """All instances of one observation and their occlusion status (indices agree).

    Each instance is the project's one instance type, :class:`~pilepick.core.instance.Instance`
    (class id, visible and occluded ``(H, W) bool`` masks, score in [0, 1], 1 for ground truth).

    ``exact`` is True for masks that are the ground truth (an oracle) and False for masks a model
    predicted, whose occluded parts run small and which may spill onto a neighbour (policies read
    those differently: :class:`~pilepick.policies.base.Policy`'s ``surface`` and
    :class:`~pilepick.policies.planner.OcclusionPolicy`'s ``occluded_share``).
    """

    instances: tuple[Instance, ...]
    status: OcclusionStatus
    exact: bool = False

    def subset(self, keep: list[int]) -> Perceived:
        """The instances at indices ``keep`` (in that order), with their occlusion status among
        themselves (same thresholds): edges from the left-out instances are gone."""
        if any(not 0 <= k < len(self.instances) for k in keep):
            raise InvalidArgumentError(f"indices {keep} must be in [0, {len(self.instances)})")
        instances = tuple(self.instances[k] for k in keep)
        shape = (0, 0) if not self.instances else self.instances[0].visible.shape
        visible = np.array([i.visible for i in instances], bool).reshape(len(keep), *shape)
        occluded = np.array([i.occluded for i in instances], bool).reshape(len(keep), *shape)
        status = occlusion_status(visible, occluded, inter_threshold=self.status.inter_threshold,
                                  occluded_threshold=self.status.occluded_threshold)
        return Perceived(instances=instances, status=status, exact=self.exact)

    def of_class(self, class_id: int) -> list[int]:
        """Indices of the instances of a class, most confident first."""
        found = [k for k, inst in enumerate(self.instances) if inst.class_id == class_id]
        return sorted(found, key=lambda k: -self.instances[k].score)


def perceived_from_masks(class_ids: np.ndarray, scores: np.ndarray, visible: np.ndarray, occluded: np.ndarray,
                         inter_threshold: float = DEFAULT_INTER_THRESHOLD,
                         occluded_threshold: float = DEFAULT_OCCLUDED_THRESHOLD, exact: bool = False) -> Perceived:
    """Build a :class:`Perceived` from (N,) class ids, (N,) scores and (N, H, W) masks (``exact``:
    the ground truth's, not a model's)."""
    class_ids, scores = np.asarray(class_ids), np.asarray(scores)
    if not (len(class_ids) == len(scores) == len(visible) == len(occluded)):
        raise InvalidArgumentError(
            f"class_ids {len(class_ids)}, scores {len(scores)}, visible {len(visible)} and occluded "
            f"{len(occluded)} must have the same length")
    status = occlusion_status(visible, occluded, inter_threshold=inter_threshold,
                              occluded_threshold=occluded_threshold)
    instances = tuple(Instance(int(c), v, o, float(s))
                      for c, s, v, o in zip(class_ids, scores, visible, occluded))
    return Perceived(instances=instances, status=status, exact=bool(exact))


class Perception(ABC):
    """Turns an observation (and, for the oracle only, the env's privileged info) into instances."""

    name: str = "perception"

    @abstractmethod
    def perceive(self, observation: dict, info: dict) -> Perceived:
        """Instances seen in ``observation`` (``rgb`` (H, W, 3) uint8, ``depth`` (H, W) float32 m)."""
