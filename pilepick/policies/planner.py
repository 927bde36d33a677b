"""The paper's occlusion-aware planner (:class:`OcclusionPolicy`): remove the target's obstacles in
the perceived occlusion graph, top down, then pick the target; dig while it is not seen."""

from __future__ import annotations

import numpy as np

from pilepick.core.errors import InvalidArgumentError
from pilepick.core.image_size import at_width
from pilepick.perception.base import Perceived
from pilepick.policies.base import Policy
from pilepick.policies.choices import highest, largest_free, target_instance
from pilepick.policies.pixels import BORDER_PX, depth_image, touching_higher

__all__ = ["DEFAULT_DIG", "DEFAULT_DOUBT", "DEFAULT_OCCLUDED_SHARE", "DIG_RULES", "OcclusionPolicy"]

#: How :class:`OcclusionPolicy` digs while it does not see the target: the largest object that
#: nothing occludes (:func:`~pilepick.policies.choices.largest_free`), or the highest object
#: (:func:`~pilepick.policies.choices.highest`).
DIG_RULES = ("largest", "highest")

#: Default of ``OcclusionPolicy(occluded_share=...)``, applied to predicted masks only (exact ones
#: have edges for every true obstacle). Chosen on the validation episodes 1000-1079 (relook
#: perception; ``python benchmarks/unseen_occluders.py``, the README's "The occluded share").
DEFAULT_OCCLUDED_SHARE = 0.04

#: Default of ``OcclusionPolicy(doubt=...)``, applied to predicted masks only (an exact mask's score
#: is 1). Chosen on validation states of episodes 1000-1159 and kept on 320 validation episodes
#: (1000-1319; relook perception; the README's "A doubtful target").
DEFAULT_DOUBT: float | None = 0.7

#: Default of ``OcclusionPolicy(dig=...)``. Chosen on the validation episodes 1000-1159 (relook
#: perception, the README's table): it removes a true obstacle more often than the highest object.
DEFAULT_DIG = "largest"


class OcclusionPolicy(Policy):
    """The paper's occlusion-aware planner.

    If the target is occluded (it has occluders in the occlusion graph: inter-instance ratio
    r(j over target) >= the status's threshold, 0.1 by default), pick an obstacle: among the
    target's ancestors in the graph (occluders, their occluders, ... up to ``max_depth`` levels, as
    the authors' code), one that nothing occludes, the highest first; then the target.
    When the target is not perceived at all (or is buried with no known occluder), dig: pick by
    the ``dig`` rule, the largest object nothing occludes by default.

    Args:
        max_depth: Recursion depth of the obstacle search (the authors' code uses 3).
        dig: :data:`DIG_RULES`: ``"largest"`` (:data:`DEFAULT_DIG`), the largest object with no
            perceived occluder (:func:`~pilepick.policies.choices.largest_free`), or ``"highest"``,
            the highest object (the paper's planner as first built here).
        target_gate: when given, the target counts as occluded only if its own occlusion ratio
            (occluded / amodal area) is at least this (the paper's demo: 0.3; the authors'
            code: 0.1); below it, the target is picked although it has occluders.
        occluded_share: for predicted masks (``Perceived.exact`` False), a target with no
            occluder in the graph whose occlusion ratio is at least this still counts as
            occluded, by the instance seen over most of its occluded part (any overlap, below the
            graph's inter-instance threshold), and that one's ancestors: a predicted occluded mask
            is often too small for an edge (see :meth:`covering`). Default
            :data:`DEFAULT_OCCLUDED_SHARE`; None turns it off. Exact masks are read as they are:
            there an occluder below the graph's threshold is no obstacle.
        doubt: for predicted masks, a target still without obstacles whose detection score is
            below this is taken as lying under the highest perceived neighbour that touches it
            and stands higher along their border (:meth:`doubted`), and that one's ancestors: a
            partly hidden target is detected with a low score while its predicted occluded mask
            is often empty. Default :data:`DEFAULT_DOUBT`; None turns it off.
        surface, filters: as :class:`Policy`.
    """

    name = "occlusion"

    def __init__(self, max_depth: int = 3, target_gate: float | None = None, dig: str = DEFAULT_DIG,
                 occluded_share: float | None = DEFAULT_OCCLUDED_SHARE, doubt: float | None = DEFAULT_DOUBT,
                 **options: object) -> None:
        super().__init__(**options)  # type: ignore[arg-type]
        if dig not in DIG_RULES:
            raise InvalidArgumentError(f"dig must be one of {DIG_RULES}, got {dig!r}")
        if isinstance(max_depth, bool) or not isinstance(max_depth, int) or max_depth < 1:
            raise InvalidArgumentError(f"max_depth {max_depth!r} must be an int >= 1")
        if target_gate is not None and not 0.0 <= target_gate <= 1.0:
            raise InvalidArgumentError(f"target_gate {target_gate!r} must be in [0, 1] or None")
        if occluded_share is not None and not 0.0 <= occluded_share <= 1.0:
            raise InvalidArgumentError(f"occluded_share {occluded_share!r} must be in [0, 1] or None")
        if doubt is not None and not 0.0 <= doubt <= 1.0:
            raise InvalidArgumentError(f"doubt {doubt!r} must be in [0, 1] or None")
        self.max_depth, self.target_gate, self.dig = max_depth, target_gate, dig
        self.occluded_share, self.doubt = occluded_share, doubt

    def covering(self, perceived: Perceived, target: int) -> list[int]:
        """Obstacles of a target the graph gives none: ``[j, j's ancestors...]`` with ``j`` the
        instance whose visible mask covers most of the target's occluded mask, when the masks are
        predicted, the target's occlusion ratio reaches ``occluded_share`` and some instance covers
        any of it; else []."""
        status = perceived.status
        if (self.occluded_share is None or perceived.exact or status.occluded_area[target] == 0
                or status.occlusion_ratio[target] < self.occluded_share or status.overlap[:, target].max() == 0):
            return []
        return self._cover_first(perceived, int(np.argmax(status.overlap[:, target])), target)

    def doubted(self, perceived: Perceived, target: int, depth: np.ndarray) -> list[int]:
        """Obstacles of a doubtful target: ``[j, j's ancestors...]`` with ``j`` the highest
        instance that touches the target and stands more than 5 mm above it along their border
        (:func:`~pilepick.policies.pixels.touching_higher`), when the masks are predicted and the
        target's score is below ``doubt``; else []."""
        score = perceived.instances[target].score
        if self.doubt is None or perceived.exact or score is None or score >= self.doubt:
            return []
        others = [k for k in range(len(perceived.instances)) if k != target]
        touching = touching_higher(perceived.instances[target].visible,
                                   [perceived.instances[k].visible for k in others], depth,
                                   border_px=at_width(BORDER_PX, depth.shape[1]))
        cover = highest(perceived, depth, among=[others[i] for i in touching]) if touching else None
        return [] if cover is None else self._cover_first(perceived, cover, target)

    def _cover_first(self, perceived: Perceived, cover: int, target: int) -> list[int]:
        """``[cover, cover's ancestors (up to max_depth - 1 levels)...]``, the target left out: the
        obstacles of a target whose cover a rule named."""
        above = perceived.status.ancestors(cover, max_depth=self.max_depth - 1)
        return [cover, *(k for k in above if k != target)]

    def _dig(self, perceived: Perceived, depth: np.ndarray) -> int | None:
        return highest(perceived, depth) if self.dig == "highest" else largest_free(perceived)

    def choose(self, observation: dict, perceived: Perceived) -> int | None:
        depth = depth_image(observation)
        target = target_instance(observation, perceived, visible_only=False)
        if target is None:
            return self._dig(perceived, depth)
        status = perceived.status
        ancestors = (status.ancestors(target, max_depth=self.max_depth) or self.covering(perceived, target)
                     or self.doubted(perceived, target, depth))
        if self.target_gate is not None and perceived.instances[target].occlusion_ratio < self.target_gate:
            ancestors = []
        if not ancestors:
            return target if perceived.instances[target].visible.any() else self._dig(perceived, depth)
        free = [k for k in ancestors if not status.occluders(k)]
        return highest(perceived, depth, among=free or ancestors)
