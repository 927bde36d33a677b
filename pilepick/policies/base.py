"""The policy interface: :class:`Policy` chooses which perceived object to pick next, and its
:meth:`~Policy.act` turns the choice into the pixel to pick, robust to imperfect perception.

Policies see an observation and what a :class:`~pilepick.perception.base.Perception` made of it,
never the simulator's state, so oracle and learned perception are exchangeable. The built-in
policies are in :mod:`pilepick.policies.baselines` and :mod:`pilepick.policies.planner`; they are
asked for by spec string through :mod:`pilepick.policies.registry`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from pilepick.core.errors import InvalidArgumentError
from pilepick.core.image_size import at_width
from pilepick.perception.base import Perceived
from pilepick.policies.filters import authors_filter
from pilepick.policies.pixels import SURFACES, depth_image, highest_mask, pick_pixel, unexplained_regions

__all__ = ["DEFAULT_SURFACE", "POLICY_SURFACES", "Policy"]

#: Where a policy may pick on a mask: a :data:`~pilepick.policies.pixels.SURFACES` name, or
#: ``"auto"``: ``"piece"`` on predicted masks (``Perceived.exact`` False), where the top of the
#: mask's largest piece that no depth step cuts keeps a mask spilled onto a neighbour picked on the
#: object itself, and ``"top"`` on exact masks, which do not spill.
POLICY_SURFACES = ("auto", *SURFACES)

#: Default of every policy's ``surface``. ``"piece"`` for predicted masks was chosen on the
#: validation episodes 1000-1159 with relook perception (the README's "The pick surface").
DEFAULT_SURFACE = "auto"

class Policy(ABC):
    """Chooses which object to pick next.

    Subclasses implement :meth:`choose` (an instance index, or None when nothing is seen); the
    pixel is then the instance's :func:`~pilepick.policies.pixels.pick_pixel`, away from the
    pixels already picked in this episode (so a failed pick is retried elsewhere). :meth:`act`
    adds what every policy needs when perception is imperfect (see there).

    Args:
        surface: where on an instance's mask to pick (:data:`POLICY_SURFACES`): a depth band
            below its highest pixel (``"top"``), around its median depth (``"median"``), or below
            the highest pixel of its largest piece that no depth step cuts (``"piece"``); by default
            (``"auto"``) ``"piece"`` on predicted masks and ``"top"`` on exact ones.
        filters: apply the authors' clean-up of the perceived instances first
            (:func:`~pilepick.policies.filters.authors_filter`).
    """

    name: str = "policy"
    spec: str = "policy"  # how it was asked for, e.g. "name:options" (set by registry.make_policy)
    # Sizes in pixels of the default 320 x 240 image, scaled to the observation's (core.image_size.at_width):
    retry_radius: int = 6  # pixels around an earlier pick pixel that are not tried again
    unexplained_open_px: int = 5  # opening of unexplained_regions
    unexplained_min_area: int = 80  # pixels an unexplained region needs
    max_failed_picks: int = 2  # failed picks inside an instance before it is set aside
    unchanged_depth: float = 0.005  # metres: a pick pixel whose depth moved less than this failed

    def __init__(self, surface: str = DEFAULT_SURFACE, filters: bool = False) -> None:
        if surface not in POLICY_SURFACES:
            raise InvalidArgumentError(f"surface must be one of {POLICY_SURFACES}, got {surface!r}")
        self.surface, self.filters = surface, bool(filters)
        self.spec = self.name
        self.reset(0)

    def reset(self, seed: int | None = None) -> None:
        """Start an episode; ``seed`` makes random choices repeatable."""
        self.rng = np.random.default_rng(seed)
        self.tried: list[tuple[int, int]] = []  # pick pixels of this episode
        self.failed: list[tuple[int, int]] = []  # those after which the depth there did not change
        self._last: tuple[tuple[int, int], float] | None = None  # last pick pixel and its depth

    @abstractmethod
    def choose(self, observation: dict, perceived: Perceived) -> int | None:
        """Index into ``perceived.instances`` of the object to pick."""

    def act(self, observation: dict, perceived: Perceived) -> np.ndarray:
        """(2,) int64 action: the (row, col) to pick.

        Robust to imperfect perception, for every policy alike:

        * a pick failed when the depth at its pixel did not change by the next observation; an
          instance holding ``max_failed_picks`` failed pick pixels is set aside while
          :meth:`choose` has anything else to choose (not the target: it is retried elsewhere
          on its surface);
        * when :meth:`choose` finds nothing, the highest thing in the bin that no instance
          explains is picked (:func:`~pilepick.policies.pixels.unexplained_regions`, from depth
          and ``observation["bin_mask"]``): digging on through objects perception missed;
        * then the set-aside instances are tried again; with nothing at all, the image centre.
        """
        depth = depth_image(observation)
        if self._last is not None:
            (row, col), before = self._last
            if abs(float(depth[row, col]) - before) < self.unchanged_depth:
                self.failed.append((row, col))
        if self.filters:
            perceived = perceived.subset(authors_filter(perceived, int(observation["target"])))
        region = self._region(observation, perceived)
        if region is None:
            pixel = (depth.shape[0] // 2, depth.shape[1] // 2)
        else:
            pixel = pick_pixel(self._untried(region), depth, surface=self.surface_for(perceived))
            self.tried.append(pixel)
        self._last = (pixel, float(depth[pixel]))
        return np.array(pixel, dtype=np.int64)

    def surface_for(self, perceived: Perceived) -> str:
        """The :func:`~pilepick.policies.pixels.pick_pixel` surface for these masks (``"auto"``
        resolved: ``"top"`` for exact masks, ``"piece"`` for predicted ones)."""
        if self.surface != "auto":
            return self.surface
        return "top" if perceived.exact else "piece"

    def _region(self, observation: dict, perceived: Perceived) -> np.ndarray | None:
        """(H, W) bool region to pick in, in the order :meth:`act` states, or None."""
        set_aside = self._set_aside(observation, perceived)
        keep = [k for k in range(len(perceived.instances)) if k not in set_aside]
        choice = self.choose(observation, perceived.subset(keep) if set_aside else perceived)
        if choice is not None:
            return perceived.instances[keep[choice]].visible
        region = self._unexplained(observation, perceived)
        if region is not None or not set_aside:
            return region
        choice = self.choose(observation, perceived)
        return None if choice is None else perceived.instances[choice].visible

    def _set_aside(self, observation: dict, perceived: Perceived) -> set[int]:
        """Instances other than the target's class holding ``max_failed_picks`` failed pick pixels."""
        if len(self.failed) < self.max_failed_picks:
            return set()
        rows, cols = np.array(self.failed).T
        target = int(observation["target"])
        return {k for k, inst in enumerate(perceived.instances) if inst.class_id != target
                and int(np.count_nonzero(inst.visible[rows, cols])) >= self.max_failed_picks}

    def _unexplained(self, observation: dict, perceived: Perceived) -> np.ndarray | None:
        """The highest region in the bin that no perceived instance covers, or None (also when the
        observation has no ``bin_mask``)."""
        if "bin_mask" not in observation:
            return None
        depth = depth_image(observation)
        explained = np.zeros(depth.shape, bool)
        for inst in perceived.instances:
            explained |= inst.visible
        width = depth.shape[1]
        regions = unexplained_regions(depth, observation["bin_mask"], explained,
                                      min_area=at_width(self.unexplained_min_area, width, power=2),
                                      open_px=at_width(self.unexplained_open_px, width))
        best = highest_mask(regions, depth)
        return None if best is None else regions[best]

    def _untried(self, visible: np.ndarray) -> np.ndarray:
        """The mask without disks around pixels already picked this episode (a pick that left the
        object there failed: try elsewhere on it). The whole mask when nothing would be left."""
        if not self.tried:
            return visible
        rows, cols = np.ogrid[:visible.shape[0], :visible.shape[1]]
        radius = at_width(self.retry_radius, visible.shape[1])
        keep = visible.copy()
        for r, c in self.tried:
            keep &= (rows - r) ** 2 + (cols - c) ** 2 > radius ** 2
        return keep if keep.any() else visible
