"""Oracle perception: the exact ground truth the environment puts in ``info``."""

from __future__ import annotations

import numpy as np

from pilepick.core.errors import InvalidArgumentError
from pilepick.perception.base import Perceived, Perception, perceived_from_masks


class OraclePerception(Perception):
    """Perfect instances from ``info["ground_truth"]`` (all with score 1).

    Every object in the camera's view is reported, fully hidden ones included (with an empty
    visible mask): the oracle knows what lies under the pile, so a buried target's occluders are
    known. Objects outside the view (empty silhouette) are left out. The result is marked
    ``exact`` (:class:`~pilepick.perception.base.Perceived`): policies read its masks as they are.
    """

    name = "oracle"

    def perceive(self, observation: dict, info: dict) -> Perceived:
        try:
            gt = info["ground_truth"]
        except KeyError as exc:
            raise InvalidArgumentError("OraclePerception needs info['ground_truth'] from PilePickEnv") from exc
        visible, occluded = gt.visible, gt.occluded
        amodal = (visible | occluded).reshape(len(visible), -1)
        keep = np.flatnonzero(amodal.any(axis=1))
        return perceived_from_masks(gt.class_ids[keep], np.ones(len(keep)), visible[keep], occluded[keep], exact=True)
