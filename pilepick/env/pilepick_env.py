"""``PilePick-v0``: find and pick a target from a pile, as a Gymnasium environment.

Each step is one pick-and-place at a pixel of the top camera: the lifted object goes to the
target box if it is the target, to the obstacle bin otherwise. The episode terminates when the
target lies in the box, and is truncated after the pick budget or when the source bin is empty.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pilepick.assets import Catalog, load_catalog
from pilepick.assets.robot import ArmConfig, FloatingCupConfig
from pilepick.env.scoring import EpisodeScores, judge_pick
from pilepick.errors import InvalidArgumentError, PileGenerationError, UnknownNameError
from pilepick.robot.pick import PickResult, pick
from pilepick.robot.robots import SuctionRobot, make_robot
from pilepick.sim.ground_truth import GroundTruth, SupportGraph, render_ground_truth
from pilepick.sim.occlusion import OcclusionStatus
from pilepick.sim.pile import Pile, make_pile
from pilepick.sim.render import DEFAULT_SIZE, SceneRenderer

DIFFICULTIES = ("any", "occluded")
MAX_DEPTH = 10.0  # m, upper bound of the depth observation


@dataclass(frozen=True)
class EnvConfig:
    """Settings of :class:`PilePickEnv` (reset options override the pile ones per episode).

    Attributes:
        num_objects: Objects per pile.
        difficulty: ``any``, or ``occluded`` (the target's occlusion ratio is at least
            ``occluded_ratio`` at the start).
        occluded_ratio: Threshold of the ``occluded`` difficulty (the paper's 0.3).
        robot: ``arm`` (7-DoF arm with mink IK) or ``floating`` (a floating suction cup, faster).
        width: Image width, pixels.
        height: Image height, pixels.
        pick_budget: Picks before truncation; None: the number of objects.
        success_reward: Reward when the target reaches the box.
        pick_cost: Reward subtracted per pick.
        max_pile_tries: Piles tried per reset to meet the difficulty.
    """

    num_objects: int = 10
    difficulty: str = "any"
    occluded_ratio: float = 0.3
    robot: str = "arm"
    width: int = DEFAULT_SIZE[0]
    height: int = DEFAULT_SIZE[1]
    pick_budget: int | None = None
    success_reward: float = 1.0
    pick_cost: float = 0.02
    max_pile_tries: int = 20

    def __post_init__(self) -> None:
        if self.difficulty not in DIFFICULTIES:
            raise UnknownNameError(f"unknown difficulty {self.difficulty!r}; expected one of {DIFFICULTIES}")
        if self.robot not in ("arm", "floating"):
            raise UnknownNameError(f"unknown robot {self.robot!r}; expected 'arm' or 'floating'")
        if self.num_objects < 1:
            raise InvalidArgumentError(f"num_objects {self.num_objects} must be >= 1")


@dataclass(frozen=True, eq=False)
class StateTruth:
    """Privileged ground truth of the objects still in the source bin, for oracles and analysis.

    (An object, not a dict of arrays, so that vector environments keep it whole: the number of
    objects differs between environments.)

    Attributes:
        indices: (N,) scene indices of the objects.
        class_ids: (N,) catalog class ids.
        names: N class names.
        visible: (N, H, W) bool visible masks (top camera).
        occluded: (N, H, W) bool occluded masks.
        occlusion: Occlusion status of these masks (indices are positions 0..N-1).
        support: Which object rests on which (same positions).
    """

    indices: np.ndarray
    class_ids: np.ndarray
    names: tuple[str, ...]
    visible: np.ndarray
    occluded: np.ndarray
    occlusion: OcclusionStatus
    support: SupportGraph

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, StateTruth):
            return NotImplemented
        arrays = ("indices", "class_ids", "visible", "occluded")
        return (self.names == other.names
                and all(np.array_equal(getattr(self, a), getattr(other, a)) for a in arrays)
                and self.occlusion.to_dict() == other.occlusion.to_dict()
                and self.support.to_dict() == other.support.to_dict())

    __hash__ = None  # type: ignore[assignment]

    @classmethod
    def of(cls, truth: GroundTruth) -> StateTruth:
        return cls(indices=np.array([i.index for i in truth.instances], dtype=np.int64),
                   class_ids=np.array([i.class_id for i in truth.instances], dtype=np.int64),
                   names=tuple(i.name for i in truth.instances), visible=truth.visible_masks,
                   occluded=truth.occluded_masks, occlusion=truth.occlusion, support=truth.support)


@dataclass
class _Episode:
    pile: Pile
    robot: SuctionRobot
    renderer: SceneRenderer
    target: int  # scene index of the target
    budget: int
    pile_seed: int
    bin_mask: np.ndarray  # (H, W) int8, see PilePickEnv
    scores: EpisodeScores = field(default_factory=EpisodeScores)
    truth: GroundTruth | None = None
    last_pick: PickResult | None = None


class PilePickEnv(gym.Env):
    """Target retrieval from a pile with a suction robot.

    Observation: ``{"rgb": (H, W, 3) uint8, "depth": (H, W) float32 metres, "target": class id,
    "bin_mask": (H, W) int8}`` from the top camera. ``bin_mask`` is 1 on the pixels that see the
    source bin's floor (its interior, projected at floor height): what a calibrated cell knows
    of its bin, the same in every step, with nothing about the objects.
    Action: the pixel to pick, ``MultiDiscrete([H, W])`` as (row, col).
    Reward: ``success_reward`` when the target reaches the box, minus ``pick_cost`` per pick.

    ``reset(seed=..., options={...})`` options: ``num_objects``, ``classes`` (names or ids),
    ``target`` (a class name or id among the pile's), ``difficulty`` (``any`` | ``occluded``).

    ``info``: ``ground_truth`` (a :class:`StateTruth`: privileged state of the objects still in
    the source bin), ``target_index`` (position of the target in it, or -1 when it has left the
    bin), ``pile_seed``, ``pick`` (the last :class:`~pilepick.robot.pick.PickResult`), ``scores``
    (see :mod:`pilepick.env.scoring`). Everything in ``info`` and the observation is
    deterministic given the reset seed and the actions (the pick's ``wall_time`` is left out of
    its equality).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None,
                 catalog: Catalog | None = None, **overrides: Any) -> None:
        super().__init__()
        base = config or EnvConfig()
        self.config = EnvConfig(**{**base.__dict__, **overrides}) if overrides else base
        if render_mode not in (None, "rgb_array"):
            raise UnknownNameError(f"unknown render_mode {render_mode!r}; expected None or 'rgb_array'")
        self.render_mode = render_mode
        self.catalog = catalog if catalog is not None else load_catalog()
        h, w = self.config.height, self.config.width
        self.observation_space = spaces.Dict({
            "rgb": spaces.Box(0, 255, (h, w, 3), np.uint8),
            "depth": spaces.Box(0.0, MAX_DEPTH, (h, w), np.float32),
            "target": spaces.Discrete(max(o.class_id for o in self.catalog) + 1),
            "bin_mask": spaces.MultiBinary([h, w]),
        })
        self.action_space = spaces.MultiDiscrete([h, w])
        self._episode: _Episode | None = None

    # ----------------------------------------------------------------- reset
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"num_objects", "classes", "target", "difficulty"}
        if unknown:
            raise InvalidArgumentError(f"unknown reset options {sorted(unknown)}; expected num_objects, classes, "
                                       "target, difficulty")
        difficulty = options.get("difficulty", self.config.difficulty)
        if difficulty not in DIFFICULTIES:
            raise UnknownNameError(f"unknown difficulty {difficulty!r}; expected one of {DIFFICULTIES}")
        self.close()
        robot_config = ArmConfig() if self.config.robot == "arm" else FloatingCupConfig()
        for _ in range(self.config.max_pile_tries):
            pile_seed = int(self.np_random.integers(2**31 - 1))
            pile = make_pile(pile_seed, None if options.get("classes") else options.get("num_objects",
                             self.config.num_objects), options.get("classes"), catalog=self.catalog,
                             robot=robot_config)
            renderer = SceneRenderer(pile.scene, self.config.width, self.config.height)
            truth = render_ground_truth(renderer)
            target = self._choose_target(truth, options.get("target"), difficulty)
            if target is not None:
                break
            renderer.close()
        else:
            raise PileGenerationError(f"no pile in {self.config.max_pile_tries} tries had a target meeting "
                                      f"difficulty {difficulty!r}")
        budget = self.config.pick_budget or len(pile.scene.instances)
        bin_mask = truth.camera.polygon_mask(pile.scene.layout.source_bin.floor_corners()).astype(np.int8)
        self._episode = _Episode(pile=pile, robot=make_robot(pile.scene), renderer=renderer, target=target,
                                 budget=budget, pile_seed=pile_seed, bin_mask=bin_mask, truth=truth)
        return self._observation(), self._info()

    def _choose_target(self, truth: GroundTruth, wanted: str | int | None, difficulty: str) -> int | None:
        """Scene index of the target, or None when this pile has no suitable one."""
        eligible = [i for i in truth.instances if i.visible.any() or difficulty == "occluded"]
        if difficulty == "occluded":
            eligible = [i for i in eligible if i.amodal.any() and i.occlusion_ratio >= self.config.occluded_ratio]
        if wanted is not None:
            cid = self.catalog.get(wanted).class_id if isinstance(wanted, str) else int(wanted)
            if cid not in {i.class_id for i in truth.instances}:
                raise InvalidArgumentError(f"target {wanted!r} is not among the pile's classes "
                                           f"{sorted({i.name for i in truth.instances})}")
            eligible = [i for i in eligible if i.class_id == cid]
        if not eligible:
            return None
        return int(eligible[int(self.np_random.integers(len(eligible)))].index)

    # ------------------------------------------------------------------ step
    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        ep = self._require_episode()
        row, col = self._check_action(action)
        truth = ep.truth
        assert truth is not None
        positions = {inst.index: p for p, inst in enumerate(truth.instances)}
        target_pos = positions.get(ep.target)
        seen = int(truth.instance_map[row, col])
        result = pick(ep.robot, (row, col), truth.depth, truth.camera,
                      destination=lambda k: "target_box" if k == ep.target else "obstacle_bin")
        in_box = ep.pile.scene.layout.target_box.contains(
            ep.pile.scene.data.xipos[ep.pile.scene.instances[ep.target].body_id])
        if target_pos is not None:
            judgement = judge_pick(truth.occlusion, target_pos, positions.get(result.picked) if result.picked is not None
                                   else None, positions.get(seen))
            ep.scores.add(judgement, len(result.dragged), result.sim_time, in_box)
        ep.last_pick = result
        remaining = self._in_source_bin()
        ep.truth = render_ground_truth(ep.renderer, indices=remaining)
        reward = (self.config.success_reward if in_box else 0.0) - self.config.pick_cost
        terminated = bool(in_box)
        target_lost = ep.target not in remaining  # and not in the box: it cannot succeed any more
        truncated = not terminated and (ep.scores.num_picks >= ep.budget or not remaining or target_lost)
        return self._observation(), float(reward), terminated, bool(truncated), self._info()

    def _check_action(self, action: Any) -> tuple[int, int]:
        a = np.asarray(action)
        if a.shape != (2,):
            raise InvalidArgumentError(f"action must have shape (2,) = (row, col), got shape {a.shape}")
        if not np.issubdtype(a.dtype, np.integer):
            raise InvalidArgumentError(f"action must be integers (row, col), got dtype {a.dtype}")
        h, w = self.config.height, self.config.width
        if not (0 <= a[0] < h and 0 <= a[1] < w):
            raise InvalidArgumentError(f"action {a.tolist()} is outside the image: row in [0, {h}), col in [0, {w})")
        return int(a[0]), int(a[1])

    def _in_source_bin(self) -> list[int]:
        scene = self._require_episode().pile.scene
        return [i.index for i in scene.instances
                if not scene.is_parked(i.index) and scene.layout.source_bin.contains(scene.data.xipos[i.body_id])]

    # ------------------------------------------------------- obs, info, render
    def _require_episode(self) -> _Episode:
        if self._episode is None:
            raise InvalidArgumentError("call reset() before step() or render()")
        return self._episode

    def _observation(self) -> dict:
        ep = self._require_episode()
        truth = ep.truth
        assert truth is not None
        return {"rgb": truth.rgb, "depth": np.clip(truth.depth, 0.0, MAX_DEPTH).astype(np.float32),
                "target": np.int64(ep.pile.scene.instances[ep.target].class_id), "bin_mask": ep.bin_mask.copy()}

    def _info(self) -> dict:
        ep = self._require_episode()
        truth = ep.truth
        assert truth is not None
        indices = [i.index for i in truth.instances]
        return {
            "ground_truth": StateTruth.of(truth),
            "target_index": indices.index(ep.target) if ep.target in indices else -1,
            "pile_seed": ep.pile_seed,
            "pick": ep.last_pick,
            "scores": ep.scores.to_dict(),
        }

    @property
    def robot(self) -> SuctionRobot:
        """The current episode's robot (e.g. to attach a recorder to its ticks)."""
        return self._require_episode().robot

    @property
    def renderer(self) -> SceneRenderer:
        """The current episode's renderer."""
        return self._require_episode().renderer

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return self._require_episode().renderer.rgb("oblique")

    def close(self) -> None:
        if self._episode is not None:
            self._episode.renderer.close()
            self._episode = None
