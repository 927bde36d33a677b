"""Picking policies: from an observation and what a :class:`~pilepick.perception.Perception` made of
it, the pixel to pick. Policies never see the simulator's state, so oracle and learned perception
are exchangeable.
"""

from __future__ import annotations

import re
from abc import ABC, abstractmethod

import numpy as np

from pilepick.core.errors import InvalidArgumentError, UnknownNameError
from pilepick.perception.base import Perceived
from pilepick.policies.filters import authors_filter
from pilepick.core.image_size import at_width
from pilepick.policies.pixels import (BORDER_PX, SURFACES, depth_image, highest_mask, pick_pixel, touching_higher,
                                      unexplained_regions)

#: Where a policy may pick on a mask: a :data:`~pilepick.policies.pixels.SURFACES` name, or
#: ``"auto"``: ``"piece"`` on predicted masks (``Perceived.exact`` False), where the top of the
#: mask's largest piece that no depth step cuts keeps a mask spilled onto a neighbour picked on the
#: object itself, and ``"top"`` on exact masks, which do not spill.
POLICY_SURFACES = ("auto", *SURFACES)

#: Default of every policy's ``surface``. ``"piece"`` for predicted masks was chosen on the
#: validation episodes 1000-1159 with relook perception (the README's "The pick surface").
DEFAULT_SURFACE = "auto"

#: How :class:`OcclusionPolicy` digs while it does not see the target: the largest object that
#: nothing occludes (:func:`largest_free`), or the highest object (:func:`highest`).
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
    spec: str = "policy"  # how it was asked for: the name, or "name:options" (set by make_policy)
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


def visible_instances(perceived: Perceived) -> list[int]:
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


class RandomPolicy(Policy):
    """Pick a random visible object."""

    name = "random"

    def choose(self, observation: dict, perceived: Perceived) -> int | None:
        seen = visible_instances(perceived)
        return int(self.rng.choice(seen)) if seen else None


class GreedyPolicy(Policy):
    """Pick the target wherever it is visible; when it is not seen, dig: pick the highest object."""

    name = "greedy"

    def choose(self, observation: dict, perceived: Perceived) -> int | None:
        target = target_instance(observation, perceived)
        return target if target is not None else highest(perceived, depth_image(observation))


class HeightPolicy(Policy):
    """The paper's height-order baseline: always pick the highest object (from depth).

    The episode ends when the target has been picked, so the target is picked when it is the
    highest object.
    """

    name = "height"

    def choose(self, observation: dict, perceived: Perceived) -> int | None:
        return highest(perceived, depth_image(observation))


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
            perceived occluder (:func:`largest_free`), or ``"highest"``, the highest object (the
            paper's planner as first built here).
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


POLICIES: dict[str, type[Policy]] = {p.name: p for p in (RandomPolicy, GreedyPolicy, HeightPolicy, OcclusionPolicy)}

def _optional_float(value: str) -> float | None:
    """A spec value: ``"none"`` or ``"off"`` -> None, else the float."""
    return None if value.lower() in ("none", "off") else float(value)


#: Options a policy spec may set, with their parsers (see :func:`make_policy`).
POLICY_OPTIONS = {"surface": str, "filters": lambda v: v.lower() in ("1", "true", "yes", "on"),
                  "max_depth": int, "target_gate": float, "dig": str,
                  "occluded_share": _optional_float, "doubt": _optional_float}


def parse_policy_spec(spec: str) -> tuple[str, dict[str, object]]:
    """``"name"`` or ``"name:key=value,key=value"`` -> (name, options); raises UnknownNameError for
    an unknown name or option and InvalidArgumentError for a value that does not parse."""
    name, _, rest = str(spec).partition(":")
    if name not in POLICIES:
        raise UnknownNameError(f"unknown policy {name!r}; expected one of {sorted(POLICIES)}")
    options: dict[str, object] = {}
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        if key not in POLICY_OPTIONS or not eq:
            raise UnknownNameError(f"policy option {item!r} in {spec!r} is not KEY=VALUE with KEY one of "
                                   f"{sorted(POLICY_OPTIONS)}")
        try:
            options[key] = POLICY_OPTIONS[key](value)
        except ValueError:
            raise InvalidArgumentError(f"policy option {key}={value!r} in {spec!r} does not parse") from None
    return name, options


def make_policy(spec: str) -> Policy:
    """A policy by name, one of ``random``, ``greedy``, ``height``, ``occlusion``, optionally with
    options: ``"occlusion:surface=top,filters=1,target_gate=0.3,max_depth=3,dig=largest"`` (``surface``
    and ``filters`` for every policy, ``max_depth``, ``target_gate``, ``dig`` and ``occluded_share`` for
    ``occlusion``)."""
    name, options = parse_policy_spec(spec)
    try:
        policy = POLICIES[name](**options)
    except TypeError as err:
        raise InvalidArgumentError(f"policy {name!r} does not take the options of {spec!r}: {err}") from None
    policy.spec = str(spec)
    return policy


def split_policy_list(text: str) -> tuple[str, ...]:
    """``"greedy,occlusion:surface=top,filters=1"`` -> ``("greedy", "occlusion:surface=top,filters=1")``:
    a comma starts a new policy only where a policy name follows (the options have commas too)."""
    names = "|".join(sorted(POLICIES, key=len, reverse=True))
    parts = re.split(rf",\s*(?=(?:{names})(?::|,|$))", text.strip())
    return tuple(p.strip() for p in parts if p.strip())


def check_policy(spec: str) -> None:
    """Raise UnknownNameError / InvalidArgumentError unless :func:`make_policy` accepts ``spec``."""
    make_policy(spec)
