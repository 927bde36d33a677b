"""Scores of a target-retrieval episode, judged pick by pick on the ground truth of that moment.

A pick before the target is *required* when it removes an ancestor of the target in the
ground-truth occlusion graph of that moment (an object occluding the target, or occluding one of
its occluders, ...). The target is *occluded* while it has at least one occluder in that graph.

- ``success``: the target lies in the target box.
- ``order_correct``: success, every pick before the target removed a required obstacle, and the
  target was never attempted while occluded. (A pick that lifted nothing removed no obstacle, so
  it breaks the order too; such picks are also counted in ``failed_picks``.)
- ``unnecessary_picks``: picks that removed an object that was not a required obstacle.
- ``premature_target_picks``: picks at the target (lifting it, or aimed at it) while it was occluded.
- ``collateral``: objects that left the source bin without being the picked one.
- ``judged``: the picks were judged on the ground truth (False for an environment made with
  ``privileged=False``: ``order_correct``, ``unnecessary_picks`` and ``premature_target_picks``
  are then None, as no occlusion graph was rendered).
- ``sim_time``: simulated seconds of the picks. (Wall-clock time is not a score: it differs between
  runs, and scores are deterministic given the seed and actions; :mod:`pilepick.bench` measures it.)
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from pilepick.sim.occlusion import OcclusionStatus


@dataclass(frozen=True)
class PickJudgement:
    """How one pick relates to the target, from the ground truth just before it.

    Attributes:
        target_occluded: The target had occluders.
        lifted_target: The pick lifted the target.
        attempted_target: The pick lifted the target or was aimed at it.
        required: The pick removed a required obstacle.
        unnecessary: The pick removed an object other than the target that was not required.
        failed: Nothing was lifted.
    """

    target_occluded: bool
    lifted_target: bool
    attempted_target: bool
    required: bool
    unnecessary: bool
    failed: bool

    @property
    def breaks_order(self) -> bool:
        """Whether this pick makes the episode's picking order incorrect."""
        if self.attempted_target:
            return self.target_occluded
        return not self.required


def judge_pick(status: OcclusionStatus, target: int, lifted: int | None, aimed_at: int | None) -> PickJudgement:
    """Judge a pick.

    Args:
        status: Ground-truth occlusion status just before the pick.
        target: Index of the target in ``status``.
        lifted: Index of the lifted object, or None.
        aimed_at: Index of the object visible at the picked pixel, or None.
    """
    occluded = bool(status.occluders(target))
    lifted_target = lifted == target
    ancestors = set(status.ancestors(target))
    return PickJudgement(
        target_occluded=occluded, lifted_target=lifted_target,
        attempted_target=lifted_target or (lifted is None and aimed_at == target),
        required=lifted is not None and lifted in ancestors,
        unnecessary=lifted is not None and not lifted_target and lifted not in ancestors,
        failed=lifted is None)


@dataclass
class EpisodeScores:
    """Running scores of an episode (see the module docstring)."""

    success: bool = False
    order_correct: bool = False
    num_picks: int = 0
    failed_picks: int = 0
    unnecessary_picks: int = 0
    premature_target_picks: int = 0
    collateral: int = 0
    sim_time: float = 0.0
    order_broken: bool = False
    judged: bool = True

    def add(self, judgement: PickJudgement, collateral: int, sim_time: float, target_in_box: bool) -> None:
        """Account for one pick."""
        self.num_picks += 1
        self.failed_picks += judgement.failed
        self.unnecessary_picks += judgement.unnecessary
        self.premature_target_picks += judgement.attempted_target and judgement.target_occluded
        self.collateral += collateral
        self.sim_time += sim_time
        if not self.success:
            self.order_broken |= judgement.breaks_order
        self.success = target_in_box
        self.order_correct = self.success and not self.order_broken

    def add_unjudged(self, failed: bool, collateral: int, sim_time: float, target_in_box: bool) -> None:
        """Account for one pick without its judgement (no ground truth): the order scores become unknown."""
        self.judged = False
        self.num_picks += 1
        self.failed_picks += failed
        self.collateral += collateral
        self.sim_time += sim_time
        self.success = target_in_box

    def to_dict(self) -> dict:
        out = asdict(self)
        if not self.judged:
            for key in ("order_correct", "order_broken", "unnecessary_picks", "premature_target_picks"):
                out[key] = None
        return out
