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

from pilepick.assets import Catalog, ObjectsSource, load_objects
from pilepick.assets.derived import DEFAULT_MAX_TEXTURE_SIZE, DEFAULT_MAX_VISUAL_FACES
from pilepick.assets.robot import ArmConfig, FloatingCupConfig
from pilepick.core.checks import check_bool, check_finite, check_threshold
from pilepick.core.errors import (EpisodeEndedError, InvalidArgumentError, NotCopyableError, PileGenerationError,
                                  UnknownNameError)
from pilepick.env.scoring import EpisodeScores, PickJudgement, judge_pick
from pilepick.env.target import choose_target, unique_classes
from pilepick.robot.pick import PickConfig, PickResult, pick
from pilepick.robot.recording import FrameRecorder
from pilepick.robot.robots import SuctionRobot, make_robot
from pilepick.sim.ground_truth import GroundTruth, SupportGraph, render_ground_truth
from pilepick.sim.occlusion import OcclusionStatus
from pilepick.sim.pile import Pile, class_list, make_pile
from pilepick.sim.camera import CameraModel
from pilepick.sim.render import DEFAULT_SIZE, SceneRenderer
from pilepick.sim.scene import OFFSCREEN_SIZE

DIFFICULTIES = ("any", "occluded")
REWARDS = ("sparse", "shaped")
RENDER_MODES = (None, "rgb_array", "rgb_array_list")
MAX_DEPTH = 10.0  # m, upper bound of the depth observation


def _is_int(value: Any) -> bool:
    """An integer that is not a bool (numpy counts ``timedelta64`` as an integer type: not here)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_, np.timedelta64))


@dataclass(frozen=True)
class EnvConfig:
    """Settings of :class:`PilePickEnv` (reset options override the pile ones per episode).

    Attributes:
        num_objects: Objects per pile.
        difficulty: ``any``, or ``occluded`` (the target's occlusion ratio is at least
            ``occluded_ratio`` at the start).
        occluded_ratio: Threshold of the ``occluded`` difficulty (the paper's 0.3).
        robot: ``arm`` (7-DoF arm with mink IK) or ``floating`` (a floating suction cup, faster).
        width: Image width, pixels (at most :data:`~pilepick.sim.scene.OFFSCREEN_SIZE`'s 640).
        height: Image height, pixels (at most 480).
        pick_budget: Picks before truncation; None: the number of objects.
        success_reward: Reward when the target reaches the box (finite).
        pick_cost: Reward subtracted per pick (finite).
        max_pile_tries: Piles tried per reset to find a target (of the difficulty, and whose
            class the pile holds once).
        objects: The object set: None (the committed catalog), a folder (an external set in the
            obj2mjcf layout, or a generated catalog; see :func:`pilepick.assets.load_objects`) or a
            loaded :class:`~pilepick.assets.Catalog`.
        max_texture_size: For an external set named by its folder: the longest texture side,
            pixels, or None (see :func:`pilepick.assets.load_objects`).
        max_visual_faces: For an external set named by its folder: the most triangles of a
            visual mesh, or None.
        subset: Names of the object set's classes that piles are drawn from (a tuple of names;
            their class ids are kept), or None: every class of the set. Like ``pilepick dataset
            sim --classes``: a model trained on a few classes is benchmarked on piles of those. A
            learned perception is checked against the whole set (``info["catalog"]``), so a model
            of the set may pick from piles of a subset too.
        allow_duplicates: Whether a class may appear more than once in a pile (a set with fewer
            classes than ``num_objects`` needs it). The target is always of a class the pile
            holds once (see :mod:`pilepick.env.target`).
        privileged: Put the ground truth (``info["ground_truth"]``) in ``info`` and judge every
            pick's order. False renders only the observation each step (RGB and depth: several
            times faster, and about 1.5 MB less per step through vector-env pipes); the order
            scores (``order_correct``, ``unnecessary_picks``, ``premature_target_picks``) are then
            None, and the ``shaped`` reward is not available.
        reward: ``sparse`` (default): ``success_reward`` when the target reaches the box, minus
            ``pick_cost`` per pick. ``shaped``: the same, minus ``order_penalty`` for each pick that
            breaks the picking order (removes an object that is not a required obstacle, lifts
            nothing, or goes for the target while it is occluded).
        order_penalty: Penalty of the ``shaped`` reward per order-breaking pick (finite).
        render_every: With ``render_mode="rgb_array_list"``: control ticks (of 0.01 s) between
            the frames of the arm's motion that :meth:`PilePickEnv.render` returns.
        pick: Speeds, distances and waits of every pick (a
            :class:`~pilepick.robot.pick.PickConfig`); None: the robot's default
            (:func:`~pilepick.robot.pick.default_pick_config`).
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
    objects: ObjectsSource = None
    max_texture_size: int | None = DEFAULT_MAX_TEXTURE_SIZE
    max_visual_faces: int | None = DEFAULT_MAX_VISUAL_FACES
    subset: tuple[str, ...] | list[str] | None = None  # a tuple after __post_init__
    allow_duplicates: bool = False
    privileged: bool = True
    reward: str = "sparse"
    order_penalty: float = 0.1
    render_every: int = 10
    pick: PickConfig | None = None

    def __post_init__(self) -> None:
        if self.difficulty not in DIFFICULTIES:
            raise UnknownNameError(f"unknown difficulty {self.difficulty!r}; expected one of {DIFFICULTIES}")
        if self.robot not in ("arm", "floating"):
            raise UnknownNameError(f"unknown robot {self.robot!r}; expected 'arm' or 'floating'")
        for name in ("num_objects", "max_pile_tries"):
            if not _is_int(getattr(self, name)) or getattr(self, name) < 1:
                raise InvalidArgumentError(f"{name} {getattr(self, name)!r} must be an integer >= 1")
        for name in ("success_reward", "pick_cost", "order_penalty"):  # NaN or inf would poison every return
            check_finite(name, getattr(self, name))
        check_threshold("occluded_ratio", self.occluded_ratio)
        for name in ("allow_duplicates", "privileged"):
            check_bool(name, getattr(self, name))
        if self.reward not in REWARDS:
            raise UnknownNameError(f"unknown reward {self.reward!r}; expected one of {REWARDS}")
        if self.reward == "shaped" and not self.privileged:
            raise InvalidArgumentError("reward 'shaped' judges each pick on the ground truth: it needs privileged=True")
        for name in ("width", "height", "render_every"):
            if not _is_int(getattr(self, name)) or getattr(self, name) < 1:
                raise InvalidArgumentError(f"{name} {getattr(self, name)!r} must be an integer >= 1")
        if self.width > OFFSCREEN_SIZE[0] or self.height > OFFSCREEN_SIZE[1]:
            raise InvalidArgumentError(f"image size {self.width}x{self.height} must be at most {OFFSCREEN_SIZE[0]}x"
                                       f"{OFFSCREEN_SIZE[1]} (the scene's offscreen buffer)")
        if self.pick is not None and not isinstance(self.pick, PickConfig):
            raise InvalidArgumentError(f"pick must be a PickConfig or None, got {type(self.pick).__name__}")
        if self.pick_budget is not None and (not _is_int(self.pick_budget) or self.pick_budget < 1):
            raise InvalidArgumentError(f"pick_budget {self.pick_budget!r} must be None or an integer >= 1")
        object.__setattr__(self, "subset", subset_names(self.subset))  # a list (gym.make kwargs) -> tuple


def subset_names(subset: object) -> tuple[str, ...] | None:
    """``subset`` (None, or a list or tuple of distinct class names) as a tuple; InvalidArgumentError
    otherwise. Whether the set has these names is checked when the env loads it."""
    if subset is None:
        return None
    if (not isinstance(subset, (tuple, list)) or not subset
            or not all(isinstance(n, str) and n and n.strip() == n for n in subset)):
        raise InvalidArgumentError(f"subset {subset!r:.200} must be None or a non-empty tuple of class names")
    if len(set(subset)) != len(subset):
        raise InvalidArgumentError(f"subset {subset!r:.200} names a class twice")
    return tuple(subset)


def pile_catalog(catalog: Catalog, config: EnvConfig) -> Catalog:
    """The classes piles are drawn from: ``config.subset`` of ``catalog`` (all of it without one).

    Raises:
        UnknownNameError: a subset name the set lacks.
        InvalidArgumentError: the subset holds fewer classes than ``num_objects`` and duplicates
            are not allowed.
    """
    if config.subset is None:
        return catalog
    chosen = catalog.subset(config.subset)
    if config.num_objects > len(chosen) and not config.allow_duplicates:
        raise InvalidArgumentError(
            f"num_objects {config.num_objects} exceeds the {len(chosen)} classes of subset {config.subset!r:.200}: "
            "give fewer objects, more classes or allow_duplicates=True")
    return chosen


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
    camera: CameraModel  # the top camera (fixed)
    rgb: np.ndarray  # (H, W, 3) uint8, the top camera now
    depth: np.ndarray  # (H, W) float32 metres, the top camera now
    scores: EpisodeScores = field(default_factory=EpisodeScores)
    truth: GroundTruth | None = None  # now; None when the env is not privileged (after reset)
    last_pick: PickResult | None = None
    ended: bool = False  # terminated or truncated: step() refuses until reset()
    frames: list[np.ndarray] = field(default_factory=list)  # rgb_array_list frames not yet rendered


class PilePickEnv(gym.Env):
    """Target retrieval from a pile with a suction robot.

    Observation: ``{"rgb": (H, W, 3) uint8, "depth": (H, W, 1) float32 metres (the image
    convention: one channel), "target": class id,
    "bin_mask": (H, W) int8}`` from the top camera. ``bin_mask`` is 1 on the pixels that see the
    source bin's floor (its interior, projected at floor height): what a calibrated cell knows
    of its bin, the same in every step, with nothing about the objects.
    Action: the pixel to pick, ``MultiDiscrete([H, W])`` as (row, col): two integers (not bools),
    e.g. a list, tuple or integer array; anything else raises :class:`InvalidArgumentError`.
    Reward (``EnvConfig.reward``): ``sparse``: ``success_reward`` (1) when the target reaches the
    box, minus ``pick_cost`` (0.02) per pick, so an episode returns ``1 - 0.02 * picks`` on
    success and ``-0.02 * picks`` otherwise; ``shaped``: also minus ``order_penalty`` per pick
    that breaks the picking order (see :mod:`pilepick.env.scoring`).
    The episode terminates when the target lies in the box and is truncated after the pick
    budget, when the source bin is empty or when the target left the bin elsewhere; stepping
    after either raises :class:`EpisodeEndedError` until ``reset()``.

    Render modes: ``rgb_array`` (the oblique camera now) and ``rgb_array_list`` (the frames of
    the arm's motion since the last ``render()``, one every ``render_every`` control ticks, and
    the end of each pick). To film the motion, wrap the env in
    :class:`~pilepick.env.wrappers.RecordEpisodeVideo`, which writes every frame; gymnasium's
    ``RecordVideo`` keeps only the last frame of each list (one frame per pick).
    For CNN policies (SB3's ``CnnPolicy`` / ``MultiInputPolicy``), wrap it in
    :class:`~pilepick.env.wrappers.ImageObservation`: one ``(H, W, C) uint8`` image.

    ``reset(seed=..., options={...})`` options:

    * ``classes``: the pile's objects, one class name or id per object in drop order (a list or
      tuple; one name or id alone is a one-object pile). The pile is exactly these: the
      config's ``num_objects`` does not apply; ``num_objects`` given in the same options must
      equal their number, else :class:`InvalidArgumentError`. A class listed twice needs
      ``allow_duplicates``.
    * ``num_objects``: objects of a random pile (an integer >= 1), instead of the config's.
    * ``target``: a class name or id; the pile must hold it exactly once
      (:class:`InvalidArgumentError` otherwise).
    * ``difficulty``: ``any`` | ``occluded``.

    Target: one object whose class the pile holds exactly once, since the observation names
    only a class (with ``allow_duplicates``, a class held twice is never the target); visible
    at the start (``any``), or occluded by at least ``occluded_ratio`` (``occluded``). A pile
    without such an object is dropped and another drawn, up to ``max_pile_tries``, then
    :class:`~pilepick.core.errors.PileGenerationError`; ``classes`` that hold no class once
    are refused at once.

    ``info``: ``is_success`` (the target is in the box; what SB3's Monitor and EvalCallback read),
    ``ground_truth`` (a :class:`StateTruth`: privileged state of the objects still in the source
    bin; left out with ``privileged=False``), ``target_index`` (position of the target in it, or -1 when it has left the
    bin), ``pile_seed``, ``pick`` (the last :class:`~pilepick.robot.pick.PickResult`), ``scores``
    (see :mod:`pilepick.env.scoring`). Everything in ``info`` and the observation is
    deterministic given the reset seed and the actions (the pick's ``wall_time`` is left out of
    its equality).

    Rendering contexts belong to the process that made them: make the env in each worker (as
    gymnasium's vector envs do). A process forked from one that had rendered cannot render
    (:class:`~pilepick.core.errors.RenderContextError`, at once, not a hang). The env cannot be
    copied (:class:`~pilepick.core.errors.NotCopyableError`): make another with the same config.
    """

    metadata = {"render_modes": ["rgb_array", "rgb_array_list"], "render_fps": 10}

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None,
                 catalog: Catalog | None = None, **overrides: Any) -> None:
        super().__init__()
        base = config or EnvConfig()
        self.config = EnvConfig(**{**base.__dict__, **overrides}) if overrides else base
        if render_mode not in RENDER_MODES:
            raise UnknownNameError(f"unknown render_mode {render_mode!r}; expected one of {RENDER_MODES}")
        self.render_mode = render_mode
        if catalog is not None and self.config.objects is not None:
            raise InvalidArgumentError("give catalog or objects, not both (objects= takes a Catalog too)")
        self.catalog = load_objects(catalog if catalog is not None else self.config.objects,
                                    max_texture_size=self.config.max_texture_size,
                                    max_visual_faces=self.config.max_visual_faces)
        objects = self.catalog
        self.catalog = pile_catalog(objects, self.config)
        # what a learned perception checks its classes against (public, not privileged)
        # (of the whole set: a subset keeps its ids, so a model of the set may pick from it)
        self._catalog_info = {"root": str(objects.root), "fingerprint": objects.fingerprint,
                              "classes": objects.classes}
        h, w = self.config.height, self.config.width
        self.observation_space = spaces.Dict({
            "rgb": spaces.Box(0, 255, (h, w, 3), np.uint8),
            "depth": spaces.Box(0.0, MAX_DEPTH, (h, w, 1), np.float32),
            "target": spaces.Discrete(max(o.class_id for o in self.catalog) + 1),
            "bin_mask": spaces.MultiBinary([h, w]),
        })
        self.action_space = spaces.MultiDiscrete([h, w])
        self._episode: _Episode | None = None

    # ----------------------------------------------------------------- reset
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        if seed is not None and (not _is_int(seed) or seed < 0):
            raise InvalidArgumentError(f"seed {seed!r} must be None or an integer >= 0")
        if options is not None and not isinstance(options, dict):
            raise InvalidArgumentError(f"options must be a dict or None, got {type(options).__name__}")
        super().reset(seed=None if seed is None else int(seed))
        options = dict(options or {})
        unknown = set(options) - {"num_objects", "classes", "target", "difficulty"}
        if unknown:
            raise InvalidArgumentError(f"unknown reset options {sorted(unknown)}; expected num_objects, classes, "
                                       "target, difficulty")
        difficulty = options.get("difficulty", self.config.difficulty)
        if difficulty not in DIFFICULTIES:
            raise UnknownNameError(f"unknown difficulty {difficulty!r}; expected one of {DIFFICULTIES}")
        num_objects, classes = self._pile_request(options)
        wanted = self._wanted_target(options.get("target"))
        self.close()
        robot_config = ArmConfig() if self.config.robot == "arm" else FloatingCupConfig()
        for _ in range(self.config.max_pile_tries):
            pile_seed = int(self.np_random.integers(2**31 - 1))
            pile = make_pile(pile_seed, num_objects, classes, catalog=self.catalog,
                             robot=robot_config, allow_duplicates=self.config.allow_duplicates)
            renderer = SceneRenderer(pile.scene, self.config.width, self.config.height)
            truth = render_ground_truth(renderer)
            target = choose_target(truth.instances, self.np_random, wanted=wanted, wanted_label=options.get("target"),
                                   difficulty=difficulty, occluded_ratio=self.config.occluded_ratio)
            if target is not None:
                break
            renderer.close()
        else:
            held_once = " whose class the pile held once" if self.config.allow_duplicates else ""
            raise PileGenerationError(f"no pile in {self.config.max_pile_tries} tries had a target{held_once} meeting "
                                      f"difficulty {difficulty!r}")
        budget = self.config.pick_budget or len(pile.scene.instances)
        bin_mask = truth.camera.polygon_mask(pile.scene.layout.source_bin.floor_corners()).astype(np.int8)
        self._episode = _Episode(pile=pile, robot=make_robot(pile.scene), renderer=renderer, target=target,
                                 budget=budget, pile_seed=pile_seed, bin_mask=bin_mask, camera=truth.camera,
                                 rgb=truth.rgb, depth=truth.depth, truth=truth if self.config.privileged else None)
        if self.render_mode == "rgb_array_list":
            self._episode.frames.append(renderer.rgb("oblique"))
        return self._observation(), self._info()

    def _pile_request(self, options: dict) -> tuple[int | None, list[str | int] | None]:
        """(num_objects, classes) for :func:`make_pile` from the reset options, checked.

        ``classes`` make the pile (the config's ``num_objects`` does not apply); a
        ``num_objects`` option next to them must agree.
        """
        classes = class_list(options.get("classes"))
        num_objects = options.get("num_objects")
        if num_objects is not None and (not _is_int(num_objects) or num_objects < 1):
            raise InvalidArgumentError(f"reset option num_objects {num_objects!r} must be an integer >= 1")
        if classes is None:
            num_objects = self.config.num_objects if num_objects is None else int(num_objects)
            if self.config.allow_duplicates and num_objects > 1 and len(self.catalog) == 1:
                raise InvalidArgumentError(f"a pile of {num_objects} objects of a 1-class set holds its class more than "
                                           "once, and the target's class must be in the pile once")
            return num_objects, None
        if num_objects is not None and num_objects != len(classes):
            raise InvalidArgumentError(f"reset options num_objects {num_objects} and classes ({len(classes)} given: "
                                       f"{classes!r:.200}) disagree; the classes make the pile, give num_objects "
                                       "equal to their number or leave it out")
        ids = [self._class_id(c, "classes") for c in classes]
        if self.config.allow_duplicates and not unique_classes(ids):  # (without, make_pile refuses duplicates)
            raise InvalidArgumentError(f"reset option classes {classes!r:.200} hold no class once; the target's class "
                                       "must be in the pile once (the observation names only a class)")
        return None, classes

    def _class_id(self, value: Any, option: str) -> int:
        """The class id of a class name or id in a reset option (UnknownNameError if not in the catalog)."""
        if isinstance(value, str):
            return self.catalog.get(value).class_id
        if _is_int(value):
            return self.catalog.by_class_id(int(value)).class_id
        raise InvalidArgumentError(f"reset option {option}: {value!r} is neither a class name nor a class id")

    def _wanted_target(self, wanted: Any) -> int | None:
        return None if wanted is None else self._class_id(wanted, "target")

        # ------------------------------------------------------------------ step
    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        ep = self._require_episode()
        if ep.ended:
            raise EpisodeEndedError(f"the episode ended after {ep.scores.num_picks} picks (terminated or "
                                    "truncated): call reset() before step()")
        row, col = self._check_action(action)
        result = self._pick(ep, row, col)
        in_box = ep.pile.scene.layout.target_box.contains(
            ep.pile.scene.data.xipos[ep.pile.scene.instances[ep.target].body_id])
        judgement = self._judge(ep, row, col, result)
        if judgement is not None:
            ep.scores.add(judgement, len(result.dragged), result.sim_time, in_box)
        else:
            ep.scores.add_unjudged(result.picked is None, len(result.dragged), result.sim_time, in_box)
        ep.last_pick = result
        remaining = self._in_source_bin()
        if self.config.privileged:
            ep.truth = render_ground_truth(ep.renderer, indices=remaining)
            ep.rgb, ep.depth = ep.truth.rgb, ep.truth.depth
        else:
            ep.rgb, ep.depth = ep.renderer.rgb("top"), ep.renderer.depth("top")
        reward = (self.config.success_reward if in_box else 0.0) - self.config.pick_cost
        if self.config.reward == "shaped" and judgement is not None and judgement.breaks_order:
            reward -= self.config.order_penalty
        terminated = bool(in_box)
        target_lost = ep.target not in remaining  # and not in the box: it cannot succeed any more
        truncated = not terminated and (ep.scores.num_picks >= ep.budget or not remaining or target_lost)
        ep.ended = terminated or truncated
        return self._observation(), float(reward), terminated, bool(truncated), self._info()

    def _pick(self, ep: _Episode, row: int, col: int) -> PickResult:
        """Pick at (row, col); with ``rgb_array_list``, film the motion into ``ep.frames``."""
        recorder = None
        if self.render_mode == "rgb_array_list":
            recorder = FrameRecorder(ep.renderer, "oblique", every=self.config.render_every)
            recorder.attach(ep.robot)
        try:
            return pick(ep.robot, (row, col), ep.depth, ep.camera, destination="obstacle_bin",
                        config=self.config.pick, overrides={ep.target: "target_box"})
        finally:
            if recorder is not None:
                recorder.detach(ep.robot)
                recorder.capture()
                ep.frames.extend(recorder.frames)

    def _judge(self, ep: _Episode, row: int, col: int, result: PickResult) -> PickJudgement | None:
        """The pick judged on the ground truth before it; None without privileged ground truth."""
        truth = ep.truth
        if truth is None:
            return None
        positions = {inst.index: p for p, inst in enumerate(truth.instances)}
        target_pos = positions.get(ep.target)
        if target_pos is None:  # cannot happen: the episode ends when the target leaves the bin
            return None
        lifted = positions.get(result.picked) if result.picked is not None else None
        return judge_pick(truth.occlusion, target_pos, lifted, positions.get(int(truth.instance_map[row, col])))

    def _check_action(self, action: Any) -> tuple[int, int]:
        if isinstance(action, (list, tuple)) and any(not _is_int(v) for v in action):
            raise InvalidArgumentError(f"action must be two integers (row, col), not bools or other types; got "
                                       f"{action!r:.200}")
        try:
            a = np.asarray(action)
        except (ValueError, TypeError) as exc:  # ragged or unconvertible
            raise InvalidArgumentError(f"action must be two integers (row, col); got {action!r:.200} ({exc})") from None
        if a.shape != (2,):
            raise InvalidArgumentError(f"action must have shape (2,) = (row, col), got shape {a.shape}")
        if a.dtype.kind not in "iu":  # not bool ('b'), timedelta64 ('m'), float, object, ...
            raise InvalidArgumentError(f"action must be integers (row, col), got dtype {a.dtype}")
        h, w = self.config.height, self.config.width
        if not (0 <= a[0] < h and 0 <= a[1] < w):
            raise InvalidArgumentError(f"action {a.tolist()} is outside the image: row in [0, {h}), col in [0, {w})")
        return int(a[0]), int(a[1])

    def _in_source_bin(self) -> list[int]:
        return self._require_episode().pile.scene.in_source_bin()

    # ------------------------------------------------------- obs, info, render
    def _require_episode(self) -> _Episode:
        if self._episode is None:
            raise InvalidArgumentError("call reset() before step() or render()")
        return self._episode

    def _observation(self) -> dict:
        ep = self._require_episode()
        return {"rgb": ep.rgb, "depth": np.clip(ep.depth, 0.0, MAX_DEPTH).astype(np.float32)[..., None],
                "target": np.int64(ep.pile.scene.instances[ep.target].class_id), "bin_mask": ep.bin_mask.copy()}

    def _info(self) -> dict:
        ep = self._require_episode()
        truth = ep.truth
        indices = [i.index for i in truth.instances] if truth is not None else self._in_source_bin()
        info = {
            "is_success": bool(ep.scores.success),
            "target_index": indices.index(ep.target) if ep.target in indices else -1,
            "pile_seed": ep.pile_seed,
            "pick": ep.last_pick,
            "scores": ep.scores.to_dict(),
            "catalog": {**self._catalog_info, "classes": dict(self._catalog_info["classes"])},  # a fresh copy
        }
        if truth is not None:
            info["ground_truth"] = StateTruth.of(truth)
        return info

    @property
    def robot(self) -> SuctionRobot:
        """The current episode's robot (e.g. to attach a recorder to its ticks)."""
        return self._require_episode().robot

    @property
    def renderer(self) -> SceneRenderer:
        """The current episode's renderer."""
        return self._require_episode().renderer

    def render(self) -> np.ndarray | list[np.ndarray] | None:
        """``rgb_array``: (H, W, 3) uint8, the oblique camera now. ``rgb_array_list``: the frames
        since the last call (the arm's motion of the picks since then), then none until the next
        step. None without a render mode."""
        if self.render_mode == "rgb_array":
            return self._require_episode().renderer.rgb("oblique")
        if self.render_mode == "rgb_array_list":
            ep = self._require_episode()
            frames, ep.frames = ep.frames, []
            return frames
        return None

    def __deepcopy__(self, memo: dict) -> PilePickEnv:
        raise NotCopyableError("PilePickEnv cannot be copied (it holds a MuJoCo simulation and an OpenGL context): "
                               "make another with PilePickEnv(env.config) or gymnasium.make(...) and reset it with "
                               "the same seed")

    def __copy__(self) -> PilePickEnv:
        return self.__deepcopy__({})

    def close(self) -> None:
        if self._episode is not None:
            self._episode.renderer.close()
            self._episode = None
