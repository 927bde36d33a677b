"""One benchmark episode: what to run (:class:`BenchConfig`, :class:`EpisodeTask`), the one episode
loop (:func:`run_episode`, with an optional recorder hook), and the worker that keeps one env and
reuses it from episode to episode (:class:`EpisodeWorker`, used by every backend).

Episode ``i`` of every policy resets the environment with seed ``seed + i``, so all policies face
the same piles and targets.
"""

from __future__ import annotations

import time
import traceback
import warnings
from dataclasses import asdict, dataclass, field
from typing import Protocol

from pilepick.assets.derived import DEFAULT_MAX_TEXTURE_SIZE, DEFAULT_MAX_VISUAL_FACES
from pilepick.assets.external import ObjectSetWarning
from pilepick.assets.sources import load_objects
from pilepick.bench.order_breaks import pick_judgement
from pilepick.core.image_size import DEFAULT_SIZE
from pilepick.core.limits import MAX_EPISODES, check_at_most
from pilepick.env.pilepick_env import EnvConfig, PilePickEnv, pile_catalog
from pilepick.core.errors import InvalidArgumentError, UnknownNameError
from pilepick.perception.base import Perception
from pilepick.perception.registry import check_perception, make_perception, perception_entry
from pilepick.policies.base import Policy
from pilepick.policies.registry import POLICIES, check_distinct_policies, check_policy, make_policy
from pilepick.robot.pick import PickConfig

__all__ = ["BenchConfig", "EpisodeFailure", "EpisodeRecorder", "EpisodeRow", "EpisodeTask", "EpisodeWorker",
           "episode_tasks", "run_episode"]


@dataclass(frozen=True)
class BenchConfig:
    """What to run.

    Attributes:
        episodes: Episodes per policy.
        policies: Policy names.
        perception: A perception spec (:mod:`pilepick.perception.registry`): ``oracle`` (ground
            truth), ``relook`` (the learned segmenter) with its settings, e.g.
            ``relook:proposals=200,score_threshold=0.3,target_score_threshold=0.1,precision=bf16,
            find_target=1,occluded_bias=0.5`` (each left out: the perception's default), or a
            user's ``module.path:ClassName`` or installed name.
        weights: weights file of a learned perception (None: the shipped relook weights).
        difficulty: ``any`` or ``occluded``.
        robot: ``arm`` or ``floating``.
        seed: Seed of episode 0.
        num_objects: Objects per pile.
        width: Image width of the env's camera, pixels (the env's default 320).
        height: Image height, pixels (default 240).
        workers: Worker processes (local) or actors (Ray); None: all cores of the machine or cluster.
        objects: Object set folder (see :class:`~pilepick.env.pilepick_env.EnvConfig`); None: the
            committed catalog.
        max_texture_size: For an external set: the longest texture side, pixels, or None (see
            :func:`pilepick.assets.load_objects`).
        max_visual_faces: For an external set: the most triangles of a visual mesh, or None.
        subset: Names of the set's classes piles are drawn from (their ids kept), or None: all
            (see :class:`~pilepick.env.pilepick_env.EnvConfig`).
        allow_duplicates: Whether a class may appear more than once in a pile.
        pick: The pick primitive's settings (see :class:`~pilepick.env.pilepick_env.EnvConfig`);
            None: the robot's default.
    """

    episodes: int = 40
    policies: tuple[str, ...] = ("random", "greedy", "height", "occlusion")
    perception: str = "oracle"
    weights: str | None = None
    difficulty: str = "occluded"
    robot: str = "arm"
    seed: int = 0
    num_objects: int = 10
    width: int = DEFAULT_SIZE[0]
    height: int = DEFAULT_SIZE[1]
    workers: int | None = None
    objects: str | None = None
    max_texture_size: int | None = DEFAULT_MAX_TEXTURE_SIZE
    max_visual_faces: int | None = DEFAULT_MAX_VISUAL_FACES
    subset: tuple[str, ...] | None = None
    allow_duplicates: bool = False
    pick: PickConfig | None = None

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise InvalidArgumentError(f"episodes {self.episodes} must be >= 1")
        if not self.policies:
            raise UnknownNameError(f"no policies given; expected some of {sorted(POLICIES)}")
        for spec in self.policies:  # a name, or a name with options ("occlusion:surface=top")
            check_policy(spec)
        check_distinct_policies("policies", tuple(self.policies))
        check_at_most("episodes x policies", self.episodes * len(self.policies), MAX_EPISODES,
                      "every episode's row is kept for results.json; run more as several runs with other seeds")
        if self.workers is not None and self.workers < 1:
            raise InvalidArgumentError(f"workers {self.workers} must be >= 1 (or None: all cores)")
        # A learned perception must know these classes; an external set's warnings are given
        # here, once, and its cache entries made before any worker loads it.
        env_config = self.env_config()  # robot and difficulty names, num_objects, image size, subset
        object.__setattr__(self, "subset", env_config.subset)  # a list -> tuple
        catalog = load_objects(self.objects, max_texture_size=self.max_texture_size,
                               max_visual_faces=self.max_visual_faces)
        pile_catalog(catalog, env_config)  # the subset's names, and whether it fills a pile
        check_perception(self.perception, classes=catalog.classes, source=f"the objects {str(catalog.root)!r}",
                         **self.perception_options())

    def perception_options(self) -> dict:
        """Keyword options of :func:`~pilepick.perception.registry.make_perception` beside the spec's
        settings: ``weights`` when set."""
        return {} if self.weights is None else {"weights": self.weights}

    def env_config(self) -> EnvConfig:
        return EnvConfig(num_objects=self.num_objects, difficulty=self.difficulty, robot=self.robot,
                         width=self.width, height=self.height, objects=self.objects,
                         max_texture_size=self.max_texture_size, max_visual_faces=self.max_visual_faces,
                         subset=self.subset, allow_duplicates=self.allow_duplicates, pick=self.pick)


@dataclass(frozen=True)
class EpisodeTask:
    """One episode of one policy: reset seed ``config.seed + episode``."""

    config: BenchConfig
    policy: str
    episode: int

    @property
    def seed(self) -> int:
        return self.config.seed + self.episode


def episode_tasks(config: BenchConfig) -> list[EpisodeTask]:
    """Every episode of every policy, in (policy order, episode) order."""
    return [EpisodeTask(config, p, e) for p in config.policies for e in range(config.episodes)]


@dataclass
class EpisodeRow:
    """One episode's outcome (scores as computed by the environment; ``wall_time`` in seconds)."""

    policy: str
    episode: int
    seed: int
    target: str
    initial_occlusion: float
    scores: dict
    wall_time: float
    picks: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class EpisodeFailure:
    """An episode that raised on every attempt: its task, the attempts, the last error (``Type:
    message``) and its traceback."""

    task: EpisodeTask
    attempts: int
    error: str
    traceback: str = ""

    def describe(self, limit: int = 300) -> str:
        error = self.error if len(self.error) <= limit else self.error[:limit] + " ..."
        return (f"policy {self.task.policy!r} episode {self.task.episode} (seed {self.task.seed}, "
                f"{self.attempts} attempts): {error}")


class EpisodeRecorder(Protocol):
    """A hook of :func:`run_episode`: called after the reset, after each step and at the end."""

    def on_reset(self, env: PilePickEnv) -> None: ...

    def on_step(self, env: PilePickEnv) -> None: ...

    def on_end(self, env: PilePickEnv) -> None: ...


def run_episode(env: PilePickEnv, policy: Policy, perception: Perception, seed: int, episode: int = 0,
                recorder: EpisodeRecorder | None = None) -> EpisodeRow:
    """Run one episode to its end and return its row (the one episode loop of the benchmark).

    Each pick's entry in ``row.picks`` also holds its order judgement on the ground truth before it
    (:func:`pilepick.bench.order_breaks.pick_judgement`: ``order_break``, ``target_occlusion``).

    Args:
        recorder: Optional hook (e.g. a GIF recorder); it only observes, the episode is the same.
    """
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed)
    policy.reset(seed)
    if recorder is not None:
        recorder.on_reset(env)
    gt = info["ground_truth"]
    target_pos = info["target_index"]
    row = EpisodeRow(policy=policy.spec, episode=episode, seed=seed, target=gt.names[target_pos],
                     initial_occlusion=float(gt.occlusion.occlusion_ratio[target_pos]), scores={}, wall_time=0.0)
    done = False
    while not done:
        perceived = perception.perceive(obs, info)
        action = policy.act(obs, perceived)
        before_obs, before_info = obs, info
        obs, _, terminated, truncated, info = env.step(action)
        if recorder is not None:
            recorder.on_step(env)
        pick = info["pick"]
        row.picks.append({"picked": pick.picked_name, "destination": pick.destination, "placed_in": pick.placed_in,
                          "failure": pick.failure, "pixel": list(pick.pixel), "dragged": len(pick.dragged),
                          **pick_judgement(before_obs, before_info, perceived, action, pick, policy)})
        done = terminated or truncated
    if recorder is not None:
        recorder.on_end(env)
    row.scores = info["scores"]
    row.wall_time = time.perf_counter() - t0
    return row


class EpisodeWorker:
    """Runs episodes on one env (and perception) that it keeps while the config stays the same.

    Each backend's workers (a local process, a Ray actor) hold one of these. A failing episode is
    retried once on a fresh env; if it fails again it comes back as an :class:`EpisodeFailure`.
    Learned perceptions get one torch thread: the workers use the cores, and the results do not
    depend on the number of workers.
    """

    #: Attempts per episode (the first run and one retry).
    ATTEMPTS = 2

    def __init__(self) -> None:
        self._setting_key: tuple | None = None
        self._env: PilePickEnv | None = None
        self._perception: Perception | None = None

    @staticmethod
    def _setting(config: BenchConfig) -> tuple:
        """What the env and perception depend on (not the policies or the number of episodes)."""
        return config.env_config(), config.perception, tuple(sorted(config.perception_options().items()))

    def _setup(self, config: BenchConfig) -> None:
        if self._setting_key == self._setting(config) and self._env is not None:
            return
        self.close()
        options = config.perception_options()
        if "threads" in perception_entry(config.perception).options:
            options["threads"] = 1
        self._perception = make_perception(config.perception, **options)
        with warnings.catch_warnings():
            # The config warned about the set when it was made (in the caller's process): one
            # warning per run, not one more per worker process or actor.
            warnings.simplefilter("ignore", ObjectSetWarning)
            self._env = PilePickEnv(config.env_config())
        self._setting_key = self._setting(config)

    def run(self, task: EpisodeTask) -> EpisodeRow | EpisodeFailure:
        """The task's row, or its failure after :attr:`ATTEMPTS` attempts."""
        error, trace = "", ""
        for _ in range(self.ATTEMPTS):
            try:
                self._setup(task.config)
                assert self._env is not None and self._perception is not None
                return run_episode(self._env, make_policy(task.policy), self._perception, task.seed, task.episode)
            except Exception as exc:  # noqa: BLE001 (reported with the task's seed, never dropped)
                error, trace = f"{type(exc).__name__}: {exc}", traceback.format_exc()
                self.close()  # the retry starts from a fresh env
        return EpisodeFailure(task=task, attempts=self.ATTEMPTS, error=error, traceback=trace)

    def close(self) -> None:
        if self._env is not None:
            self._env.close()
        self._setting_key, self._env, self._perception = None, None, None
