"""Objects dropped against the pick primitive's settings: the same oracle episodes with each
:class:`~pilepick.robot.pick.PickConfig` variant.

Usage:
    python experiments/carry.py [--episodes 320] [--seed 1000] [--workers 2]
        [--variants "before:carry_speed=0.8,retreat_distance=none" "default:" ...]

Each variant is ``name:field=value,...`` over :class:`PickConfig`'s fields (``none`` for None;
nothing after the colon is the default). Every variant runs the occlusion-aware planner with the
oracle perception and the arm on the episodes ``seed .. seed + episodes - 1`` (occluded targets),
and the script prints a markdown table: drops (picks whose object fell outside its destination),
those of targets, successes, order-correct episodes, and simulated and wall seconds per episode.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import fields, replace

import pilepick  # noqa: F401  (headless default)
from pilepick.bench.episode import BenchConfig, EpisodeRow
from pilepick.bench.benchmark import run_benchmark
from pilepick.core.errors import InvalidArgumentError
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


def run(variants: list[tuple[str, PickConfig]], seed: int, episodes: int,
        workers: int) -> list[tuple[str, list[EpisodeRow]]]:
    """Each variant's episode rows (the bench's own runner and workers)."""
    return [(name, run_benchmark(BenchConfig(episodes=episodes, policies=("occlusion",), seed=seed,
                                             workers=workers, pick=config), progress=False))
            for name, config in variants]


def table(results: list[tuple[str, list[EpisodeRow]]]) -> str:
    lines = ["| variant | drops | of them targets | success | order-correct | sim s / episode | wall s / episode |",
             "|---|---|---|---|---|---|---|"]
    for name, rows in results:
        n = len(rows)
        dropped = [p for r in rows for p in r.picks if p["failure"] == "dropped"]
        lines.append(f"| {name} | {len(dropped)} | {sum(p['destination'] == 'target_box' for p in dropped)} | "
                     f"{sum(bool(r.scores['success']) for r in rows)} / {n} | "
                     f"{sum(bool(r.scores['order_correct']) for r in rows)} / {n} | "
                     f"{sum(r.scores['sim_time'] for r in rows) / n:.1f} | {sum(r.wall_time for r in rows) / n:.2f} |")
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
    results = run(variants, args.seed, args.episodes, args.workers)
    print(table(results))
    print(f"\n{args.episodes} episodes per variant (seeds {args.seed}-{args.seed + args.episodes - 1}), oracle, "
          f"occlusion-aware planner, arm; {time.perf_counter() - t0:.0f} s on {args.workers} worker(s)")


if __name__ == "__main__":
    main()
