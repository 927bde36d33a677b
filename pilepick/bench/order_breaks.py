"""Where the picking order breaks, pick by pick: every order-breaking pick of an episode, by cause.

:func:`~pilepick.bench.episode.run_episode` judges each pick as the env scores it
(:func:`pilepick.env.scoring.judge_pick`, on the ground truth just before the pick) and records
the cause of each pick that breaks the order in the episode's row (``picks[k]["order_break"]``,
None for a pick that keeps it). ``pilepick bench --order-breaks`` prints the counts per policy
(:func:`summarise_order_breaks`, :func:`order_breaks_table`) and writes them to the results files.

A pick that breaks the order is put in the first cause of :data:`CAUSES` that holds:

* **failed pick**: nothing was lifted (aimed elsewhere than the target);
* **target tried while occluded, occluders unseen**: the pick went for the target although it had
  occluders (lifting it, or aimed at it and lifting nothing), and the perceived target has no
  occluder in the perceived occlusion graph;
* **target tried while occluded, other**: the same, with perceived occluders (a gate, a wrong edge);
* **target hidden entirely** / **target partly visible, not perceived**: an object that was not an
  obstacle was lifted while no perceived instance of the target's class overlaps the true target's
  visible mask, split by whether the target had any visible pixel (a wholly hidden target cannot be
  seen from the image; the oracle still knows where it is);
* **nothing perceived at the pixel**: the pick pixel lies in no perceived mask (the policy dug
  where perception saw nothing);
* **right object, wrong pixel**: the perceived mask under the pixel is mostly (> 50 %) a true
  obstacle's, yet another object was lifted (a mask spilled onto a neighbour);
* **wrong obstacle**: the chosen object is not an obstacle of the target, split by why:
  **another detection taken for the target** (the most confident detection of the target's class,
  the one the planner works on, is not the one on the true target), **a false edge** (the chosen
  instance is an ancestor of the perceived target in the perceived graph: the target's predicted
  occluded mask reaches under an object that does not lie on it), **the target's mask spilled
  onto it** (the pick went for the perceived target, but its pixel lies on another object),
  **named by the occluded share or the doubt rule** (an instance that
  :meth:`OcclusionPolicy.covering <pilepick.policies.planner.OcclusionPolicy.covering>` or
  :meth:`~pilepick.policies.planner.OcclusionPolicy.doubted` gave the perceived target as its
  cover), or **other** (e.g. a pick elsewhere after failed ones).

The paper's demo gate: its planner picks a target less occluded than :data:`PAPER_GATE` (occluded
/ amodal area), while the env's order score counts every occluder with a ratio >= 0.1. The summary
counts the picks that tried such a target, and the episodes that would keep the order if such
targets counted as free.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pilepick.core.errors import InvalidArgumentError
from pilepick.env.scoring import judge_pick
from pilepick.perception.base import Perceived
from pilepick.policies.base import Policy
from pilepick.policies.pixels import depth_image
from pilepick.policies.planner import OcclusionPolicy

__all__ = ["CAUSES", "PAPER_GATE", "OrderBreaks", "order_break_cause", "order_breaks_table", "pick_judgement",
           "summarise_order_breaks"]

CAUSES = ("failed pick", "target tried while occluded, occluders unseen", "target tried while occluded, other",
          "target hidden entirely", "target partly visible, not perceived", "nothing perceived at the pixel",
          "right object, wrong pixel", "wrong obstacle, another detection taken for the target",
          "wrong obstacle, a false edge", "wrong obstacle, the target's mask spilled onto it",
          "wrong obstacle, named by the occluded share or the doubt rule", "wrong obstacle, other")
#: The causes of a pick that went for the occluded target.
TRIED_TARGET = CAUSES[1:3]

#: The paper's demo picks a target less occluded than this (occlusion ratio, occluded / amodal area).
PAPER_GATE = 0.3


def order_break_cause(info: dict, target_class: int, perceived: Perceived, action: np.ndarray, pick: Any,
                      policy: Policy | None = None, depth: np.ndarray | None = None) -> str | None:
    """The cause (one of :data:`CAUSES`) of a pick that breaks the order, None for one that keeps it.

    Args:
        info: the env's ``info`` just before the pick (its ``ground_truth`` and ``target_index``).
        target_class: the target's class id (the observation's ``target``).
        perceived: what the policy acted on.
        action: the ``(row, col)`` pick pixel.
        pick: the env's pick result after the step (its ``picked``: the lifted object's scene
            index, or None).
        policy, depth: the policy (an :class:`OcclusionPolicy` names covers) and the observation's
            ``(H, W)`` depth in metres; without them the "named by the occluded share or the doubt
            rule" cause is never given.
    """
    truth = info["ground_truth"]  # StateTruth: the objects in the bin, by position
    target = int(info["target_index"])
    positions = {int(index): p for p, index in enumerate(truth.indices)}
    row, col = int(action[0]), int(action[1])
    lifted = positions.get(pick.picked) if pick.picked is not None else None
    at_pixel = np.flatnonzero(truth.visible[:, row, col])
    judgement = judge_pick(truth.occlusion, target, lifted, int(at_pixel[0]) if len(at_pixel) else None)
    if not judgement.breaks_order:
        return None
    mine = _perceived_target(target_class, perceived, truth.visible[target])
    if judgement.attempted_target:
        occluders_seen = mine is not None and bool(perceived.status.ancestors(mine))
        return CAUSES[2] if occluders_seen else CAUSES[1]
    if judgement.failed:
        return CAUSES[0]
    if mine is None:
        return CAUSES[3] if not truth.visible[target].any() else CAUSES[4]
    under = [k for k, inst in enumerate(perceived.instances) if inst.visible[row, col]]
    if not under:
        return CAUSES[5]
    mask = perceived.instances[under[0]].visible
    obstacles = truth.occlusion.ancestors(target)
    if any(np.count_nonzero(mask & truth.visible[a]) > 0.5 * np.count_nonzero(mask) for a in obstacles):
        return CAUSES[6]
    if perceived.of_class(target_class)[0] != mine:  # the planner works on the most confident one
        return CAUSES[7]
    if set(under) & set(perceived.status.ancestors(mine)):
        return CAUSES[8]
    if mine in under:
        return CAUSES[9]
    named = (policy.covering(perceived, mine) + policy.doubted(perceived, mine, depth)
             if isinstance(policy, OcclusionPolicy) and depth is not None else [])
    return CAUSES[10] if set(under) & set(named) else CAUSES[11]


def _perceived_target(target_class: int, perceived: Perceived, true_visible: np.ndarray) -> int | None:
    """The most confident perceived instance of the target's class overlapping the true target's
    visible mask, or None."""
    for k in perceived.of_class(target_class):
        if np.count_nonzero(perceived.instances[k].visible & true_visible):
            return k
    return None


def pick_judgement(observation: dict, info: dict, perceived: Perceived, action: np.ndarray, pick: Any,
                   policy: Policy) -> dict[str, Any]:
    """What an episode row records of one pick's order: ``order_break`` (its cause, None when it
    keeps the order) and ``target_occlusion`` (the target's true occlusion ratio before the pick,
    in [0, 1]); both None without the privileged ground truth in ``info``."""
    if "ground_truth" not in info or int(info.get("target_index", -1)) < 0:
        return {"order_break": None, "target_occlusion": None}
    truth = info["ground_truth"]
    cause = order_break_cause(info, int(observation["target"]), perceived, action, pick, policy,
                              depth_image(observation))
    return {"order_break": cause,
            "target_occlusion": float(truth.occlusion.occlusion_ratio[int(info["target_index"])])}


@dataclass(frozen=True)
class OrderBreaks:
    """One policy's order-breaking picks over its episodes.

    Attributes:
        policy: the policy's spec.
        episodes, successes, in_order: episodes, and those that succeeded / kept the order.
        picks: all picks of the episodes.
        causes: picks per cause, every one of :data:`CAUSES` in order (0 where none).
        tried_ratios: the target's true occlusion ratio at each pick that tried it while occluded.
        in_order_gated: episodes that would keep the order if a target under :data:`PAPER_GATE`
            counted as free (successful, and every breaking pick tried such a target).
    """

    policy: str
    episodes: int
    successes: int
    in_order: int
    picks: int
    causes: dict[str, int]
    tried_ratios: tuple[float, ...]
    in_order_gated: int

    @property
    def breaking(self) -> int:
        """Picks that broke the order."""
        return sum(self.causes.values())

    def gate_line(self) -> str | None:
        """One line on the picks that tried the occluded target (None when there were none)."""
        r = self.tried_ratios
        if not r:
            return None
        return (f"{self.policy}: target tried while occluded {len(r)} picks, the target's true occlusion ratio median "
                f"{np.median(r):.2f} (range {min(r):.2f}-{max(r):.2f}); {sum(x < PAPER_GATE for x in r)} under the "
                f"paper's demo gate of {PAPER_GATE}; with such targets counted as free, {self.in_order_gated} of "
                f"{self.episodes} episodes keep the order ({self.in_order})")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (counts; ratios in [0, 1])."""
        return {"policy": self.policy, "episodes": self.episodes, "successes": self.successes,
                "in_order": self.in_order, "picks": self.picks, "breaking": self.breaking, "causes": self.causes,
                "tried_target_occlusion": list(self.tried_ratios), "paper_gate": PAPER_GATE,
                "in_order_gated": self.in_order_gated}


def summarise_order_breaks(rows: Sequence[Any], policy: str) -> OrderBreaks:
    """:class:`OrderBreaks` of ``policy``'s episode rows (:class:`~pilepick.bench.episode.EpisodeRow`);
    InvalidArgumentError when it has none, or when a pick records no judgement (a row written
    before picks were judged)."""
    mine = [r for r in rows if r.policy == policy]
    if not mine:
        raise InvalidArgumentError(f"no episodes of policy {policy!r} among the rows")
    causes = dict.fromkeys(CAUSES, 0)
    tried: list[float] = []
    picks = gated = 0
    for row in mine:
        gated_ok = True
        for pick in row.picks:
            if "order_break" not in pick:
                raise InvalidArgumentError(f"episode {row.episode} of {policy!r} records no order judgement of "
                                           "its picks")
            cause = pick["order_break"]
            picks += 1
            if cause is None:
                continue
            causes[cause] += 1
            if cause in TRIED_TARGET and pick.get("target_occlusion") is not None:
                tried.append(float(pick["target_occlusion"]))
                gated_ok &= tried[-1] < PAPER_GATE
            else:
                gated_ok = False
        gated += bool(row.scores["success"]) and gated_ok
    return OrderBreaks(policy=policy, episodes=len(mine), successes=sum(bool(r.scores["success"]) for r in mine),
                       in_order=sum(bool(r.scores["order_correct"]) for r in mine), picks=picks, causes=causes,
                       tried_ratios=tuple(tried), in_order_gated=gated)


def order_breaks_table(summaries: Sequence[OrderBreaks]) -> str:
    """Markdown: a row per cause, a column per policy (picks and their share of the policy's
    breaking picks), a total row, then each policy's :meth:`OrderBreaks.gate_line`."""
    lines = ["| cause | " + " | ".join(s.policy for s in summaries) + " |",
             "|---|" + "---|" * len(summaries)]
    for cause in CAUSES:
        cells = [f"{s.causes[cause]} ({100 * s.causes[cause] / s.breaking:.0f} %)" if s.breaking else "0"
                 for s in summaries]
        lines.append(f"| {cause} | " + " | ".join(cells) + " |")
    lines.append("| **breaking the order** | " + " | ".join(f"{s.breaking} of {s.picks} picks" for s in summaries)
                 + " |")
    notes = [line for line in (s.gate_line() for s in summaries) if line is not None]
    return "\n".join(lines + ([""] + notes if notes else []))
