"""Objects dropped against the pick primitive's settings: the same oracle episodes with each
:class:`~pilepick.robot.pick.PickConfig` variant.

Usage:
    python benchmarks/carry.py [--episodes 320] [--seed 1000] [--workers 2]
        [--variants "before:carry_speed=0.8,retreat_distance=none" "default:" ...]

Each variant is ``name:field=value,...`` over :class:`PickConfig`'s fields (``none`` for None;
nothing after the colon is the default). Every variant runs the occlusion-aware planner with the
oracle perception and the arm on the episodes ``seed .. seed + episodes - 1`` (occluded targets),
and the script prints a markdown table: drops (picks whose object fell outside its destination),
those of targets, successes, order-correct episodes, and simulated and wall seconds per episode.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time
from dataclasses import dataclass, fields, replace

import pilepick  # noqa: F401  (headless default)
from pilepick.bench.episode import run_episode
from pilepick.env.pilepick_env import EnvConfig, PilePickEnv
from pilepick.errors import InvalidArgumentError
from pilepick.perception import OraclePerception
from pilepick.policies import make_policy
from pilepick.robot.pick import PickConfig

DEFAULT_VARIANTS = (
    "before:carry_speed=0.8,retreat_distance=none",
    "slow carry only:retreat_distance=none",
    "carry 0.25:carry_speed=0.25",
    "default:",
    "carry 0.55:carry_speed=0.55",
)


def parse_variant(spec: str) -> tuple[str, PickConfig]:
    """``name:field=value,...`` -> (name, the default :class:`PickConfig` with those fields)."""
    name, sep, body = spec.partition(":")
    if not sep or not name:
        raise InvalidArgumentError(f"variant {spec!r} must read name:field=value,...")
    known = {f.name for f in fields(PickConfig)}
    changes: dict[str, float | None] = {}
    for item in filter(None, body.split(",")):
        key, eq, value = item.partition("=")
        if not eq or key not in known:
            raise InvalidArgumentError(f"variant {spec!r}: {item!r} is not field=value over {sorted(known)}")
        try:
            changes[key] = None if value == "none" else float(value)
        except ValueError:
            raise InvalidArgumentError(f"variant {spec!r}: {value!r} is not a number or none") from None
    return name, replace(PickConfig(), **changes)


@dataclass(frozen=True)
class Outcome:
    """One episode's counts."""

    drops: int
    target_drops: int
    success: bool
    order_correct: bool
    sim_time: float
    wall_time: float


_ENVS: dict[PickConfig, PilePickEnv] = {}


def _episode(job: tuple[PickConfig, int]) -> Outcome:
    config, seed = job
    env = _ENVS.get(config)
    if env is None:
        env = _ENVS[config] = PilePickEnv(EnvConfig(difficulty="occluded", pick=config))
    t0 = time.perf_counter()
    row = run_episode(env, make_policy("occlusion"), OraclePerception(), seed)
    dropped = [p for p in row.picks if p["failure"] == "dropped"]
    return Outcome(len(dropped), sum(p["destination"] == "target_box" for p in dropped), bool(row.scores["success"]),
                   bool(row.scores["order_correct"]), float(row.scores["sim_time"]), time.perf_counter() - t0)


def run(variants: list[tuple[str, PickConfig]], seeds: range, workers: int) -> list[tuple[str, list[Outcome]]]:
    jobs = [(config, seed) for _, config in variants for seed in seeds]
    if workers > 1:
        with mp.get_context("spawn").Pool(workers) as pool:
            outcomes = pool.map(_episode, jobs, chunksize=4)
    else:
        outcomes = [_episode(job) for job in jobs]
    n = len(seeds)
    return [(name, outcomes[k * n:(k + 1) * n]) for k, (name, _) in enumerate(variants)]


def table(results: list[tuple[str, list[Outcome]]]) -> str:
    lines = ["| variant | drops | of them targets | success | order-correct | sim s / episode | wall s / episode |",
             "|---|---|---|---|---|---|---|"]
    for name, rows in results:
        n = len(rows)
        lines.append(f"| {name} | {sum(r.drops for r in rows)} | {sum(r.target_drops for r in rows)} | "
                     f"{sum(r.success for r in rows)} / {n} | {sum(r.order_correct for r in rows)} / {n} | "
                     f"{sum(r.sim_time for r in rows) / n:.1f} | {sum(r.wall_time for r in rows) / n:.2f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=320)
    parser.add_argument("--seed", type=int, default=1000, help="seed of the first episode (validation seeds)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--variants", nargs="+", default=list(DEFAULT_VARIANTS))
    args = parser.parse_args()
    if args.episodes < 1 or args.workers < 1:
        parser.error(f"--episodes {args.episodes} and --workers {args.workers} must be >= 1")
    try:
        variants = [parse_variant(v) for v in args.variants]
    except InvalidArgumentError as err:
        parser.error(str(err))
    t0 = time.perf_counter()
    results = run(variants, range(args.seed, args.seed + args.episodes), args.workers)
    print(table(results))
    print(f"\n{args.episodes} episodes per variant (seeds {args.seed}-{args.seed + args.episodes - 1}), oracle, "
          f"occlusion-aware planner, arm; {time.perf_counter() - t0:.0f} s on {args.workers} worker(s)")


if __name__ == "__main__":
    main()
