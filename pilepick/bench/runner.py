"""Run picking policies on the same seeded piles, in parallel worker processes.

Episode ``i`` of every policy resets the environment with seed ``seed + i``, so all policies
face the same piles and targets. Workers are started with "spawn"; start them before the calling
process renders anything (a process holding an OpenGL context can hang its children on start).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field

from tqdm import tqdm

from pilepick.env.pilepick_env import EnvConfig, PilePickEnv
from pilepick.errors import InvalidArgumentError, UnknownNameError
from pilepick.perception.base import Perception
from pilepick.perception.learned import TARGET_SCORE_THRESHOLD, LearnedPerception, default_weights_path
from pilepick.perception.oracle import OraclePerception
from pilepick.sim.occlusion import check_threshold
from pilepick.policies.base import POLICIES, Policy, make_policy


@dataclass(frozen=True)
class BenchConfig:
    """What to run.

    Attributes:
        episodes: Episodes per policy.
        policies: Policy names.
        perception: ``oracle`` (ground truth) or ``relook`` (the learned segmenter, RGB only).
        weights: weights file of a learned perception (None: the shipped relook weights).
        target_threshold: a learned perception keeps target-class detections down to this score
            (None: :data:`~pilepick.perception.learned.TARGET_SCORE_THRESHOLD`).
        difficulty: ``any`` or ``occluded``.
        robot: ``arm`` or ``floating``.
        seed: Seed of episode 0.
        num_objects: Objects per pile.
        workers: Worker processes (default: all cores).
    """

    episodes: int = 40
    policies: tuple[str, ...] = ("random", "greedy", "height", "occlusion")
    perception: str = "oracle"
    weights: str | None = None
    target_threshold: float | None = None
    difficulty: str = "occluded"
    robot: str = "arm"
    seed: int = 0
    num_objects: int = 10
    workers: int | None = None

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise InvalidArgumentError(f"episodes {self.episodes} must be >= 1")
        unknown = [p for p in self.policies if p not in POLICIES]
        if unknown or not self.policies:
            raise UnknownNameError(f"unknown policies {unknown}; expected some of {sorted(POLICIES)}")
        make_perception(self.perception, self.weights, check_only=True, target_threshold=self.target_threshold)

    def env_config(self) -> EnvConfig:
        return EnvConfig(num_objects=self.num_objects, difficulty=self.difficulty, robot=self.robot)


#: Perceptions by name: ground truth, or a learned segmenter (``weights`` file, default the shipped one).
PERCEPTIONS = ("oracle", "relook")


def make_perception(name: str, weights: str | None = None, check_only: bool = False,
                    threads: int | None = None, target_threshold: float | None = None) -> Perception | None:
    """A perception by name; ``check_only`` validates the name (and that the weights exist).

    Args:
        weights: weights file of a learned perception (default: the shipped relook weights).
        threads: torch threads of a learned perception (None: torch's default).
        target_threshold: a learned perception's ``target_score_threshold``.
    """
    if name == "oracle":
        if weights is not None or target_threshold is not None:
            raise InvalidArgumentError("weights and target_threshold are only used by a learned perception, "
                                       "not the oracle")
        return None if check_only else OraclePerception()
    if name == "relook":
        if check_only:
            from pilepick.segment.weights import check_weights_exist

            check_weights_exist(default_weights_path() if weights is None else weights)
            if target_threshold is not None:
                check_threshold("target_threshold", target_threshold)
            return None
        target = TARGET_SCORE_THRESHOLD if target_threshold is None else target_threshold
        return LearnedPerception(weights, threads=threads, target_score_threshold=target)
    raise UnknownNameError(f"unknown perception {name!r}; expected one of {list(PERCEPTIONS)}")


@dataclass
class EpisodeRow:
    """One episode's outcome (scores as computed by the environment)."""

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


def run_episode(env: PilePickEnv, policy: Policy, perception: Perception, seed: int, episode: int = 0) -> EpisodeRow:
    """Run one episode to its end and return its row."""
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed)
    policy.reset(seed)
    gt = info["ground_truth"]
    target_pos = info["target_index"]
    row = EpisodeRow(policy=policy.name, episode=episode, seed=seed, target=gt.names[target_pos],
                     initial_occlusion=float(gt.occlusion.occlusion_ratio[target_pos]), scores={}, wall_time=0.0)
    done = False
    while not done:
        action = policy.act(obs, perception.perceive(obs, info))
        obs, _, terminated, truncated, info = env.step(action)
        pick = info["pick"]
        row.picks.append({"picked": pick.picked_name, "destination": pick.destination, "placed_in": pick.placed_in,
                          "failure": pick.failure, "pixel": list(pick.pixel), "dragged": len(pick.dragged)})
        done = terminated or truncated
    row.scores = info["scores"]
    row.wall_time = time.perf_counter() - t0
    return row


# One environment and perception per worker process, built on first use.
_WORKER: dict = {}


def _work(task: tuple[BenchConfig, str, int]) -> EpisodeRow:
    config, policy_name, episode = task
    if _WORKER.get("config") != config:
        if "env" in _WORKER:
            _WORKER["env"].close()
        # One torch thread per worker: the workers use the cores, and results do not depend on
        # the number of workers.
        _WORKER.update(config=config, env=PilePickEnv(config.env_config()),
                       perception=make_perception(config.perception, config.weights, threads=1,
                                                  target_threshold=config.target_threshold))
    return run_episode(_WORKER["env"], make_policy(policy_name), _WORKER["perception"], config.seed + episode,
                       episode)


def run_benchmark(config: BenchConfig, progress: bool = True) -> list[EpisodeRow]:
    """All episodes of all policies, sorted by (policy order, episode)."""
    tasks = [(config, p, e) for p in config.policies for e in range(config.episodes)]
    workers = config.workers or os.cpu_count() or 1
    rows: list[EpisodeRow] = []
    bar = tqdm(total=len(tasks), desc="episodes", unit="ep", disable=not progress)
    try:
        for row in _map(tasks, workers):
            rows.append(row)
            bar.update()
            bar.set_postfix_str(f"{row.policy} ep {row.episode}: {'ok' if row.scores['success'] else 'fail'}")
    finally:
        bar.close()
    order = {p: k for k, p in enumerate(config.policies)}
    return sorted(rows, key=lambda r: (order[r.policy], r.episode))


def _map(tasks: Sequence[tuple[BenchConfig, str, int]], workers: int) -> Iterator[EpisodeRow]:
    if workers <= 1:
        yield from map(_work, tasks)
        return
    with mp.get_context("spawn").Pool(workers) as pool:
        yield from pool.imap_unordered(_work, tasks)
