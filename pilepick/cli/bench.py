"""``pilepick bench``: compare picking policies on the same seeded piles (the main job)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from pilepick.cli.objects import add_objects_option, class_names, mesh_options
from pilepick.core.image_size import DEFAULT_SIZE


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="compare picking policies on the same seeded piles (runs on all cores)")
    p.add_argument("--episodes", type=int, default=40, help="episodes per policy (default 40)")
    p.add_argument("--policies", type=str, default="random,greedy,height,occlusion",
                   help="comma-separated policies (default random,greedy,height,occlusion), each optionally "
                        "with options: occlusion:surface=top,filters=1,target_gate=0.3,max_depth=3,dig=largest "
                        "(surface median|top and filters for every policy; dig highest|largest: what the "
                        "occlusion policy picks while it does not see the target); a policy of yours as "
                        "module.path:ClassName[:key=value,...], or by the name its installed package gives it "
                        "(entry points 'pilepick.policies')")
    p.add_argument("--perception", type=str, default="oracle",
                   help="oracle: exact masks (default); relook: the learned segmenter, optionally with settings: "
                        "relook:score_threshold=0.3,target_score_threshold=0.1,precision=bf16,find_target=1,"
                        "proposals=200,occluded_bias=0.5 (each left out: the weights' or the perception's default); "
                        "maskrcnn (with --weights); a perception of yours as module.path:ClassName[:key=value,...] "
                        "or by its installed name (entry points 'pilepick.perceptions')")
    p.add_argument("--weights", type=str, default=None,
                   help="with --perception relook or maskrcnn: weights file (default: the shipped "
                        "assets/weights/relook.pt)")
    p.add_argument("--difficulty", choices=("any", "occluded"), default="occluded",
                   help="occluded: the target starts >= 30 %% occluded (default)")
    p.add_argument("--robot", choices=("arm", "floating"), default="arm", help="arm (default) or floating cup")
    p.add_argument("--num-objects", type=int, default=10, help="objects per pile (default 10)")
    p.add_argument("--width", type=int, default=DEFAULT_SIZE[0],
                   help=f"camera image width, pixels (default {DEFAULT_SIZE[0]}; a learned perception works best "
                        "at its training data's size)")
    p.add_argument("--height", type=int, default=DEFAULT_SIZE[1],
                   help=f"camera image height, pixels (default {DEFAULT_SIZE[1]})")
    p.add_argument("--seed", type=int, default=0, help="seed of episode 0 (default 0)")
    add_objects_option(p)
    p.add_argument("--classes", type=str, default=None,
                   help="comma-separated object names: draw piles from only these classes of the set (default: "
                        "all), e.g. those a model was trained on with pilepick dataset sim --classes")
    add_backend_options(p)
    p.add_argument("--no-gifs", action="store_true", help="skip the per-policy GIFs")
    p.add_argument("--order-breaks", action="store_true",
                   help="also print where the order breaks: each policy's order-breaking picks by cause, judged on "
                        "the ground truth before each pick (pilepick.bench.order_breaks); written to results.json "
                        "and results.md too")
    p.add_argument("--out", type=Path, default=Path("out/bench"), help="output folder (default out/bench)")
    p.set_defaults(func=run)


def add_backend_options(p: argparse.ArgumentParser) -> None:
    """``--backend local|ray``, ``--address`` and ``--workers`` (shared with ``pilepick sweep``)."""
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local: worker processes on this machine (default); ray: Ray actors "
                        "(pip install -e \".[ray]\")")
    p.add_argument("--address", type=str, default=None,
                   help="with --backend ray: the cluster (auto, HOST:PORT or ray://HOST:PORT; "
                        "default: a Ray instance on this machine for the run)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes or Ray actors (default: all cores of the machine or cluster)")


def bench_policies(text: str, episodes: int) -> tuple[str, ...]:
    """The policies of ``--policies``, each listed once, with ``episodes`` each at most
    :data:`~pilepick.core.limits.MAX_EPISODES` in all (InvalidArgumentError otherwise)."""
    from pilepick.core.errors import InvalidArgumentError
    from pilepick.core.limits import MAX_EPISODES
    from pilepick.core.spec import split_spec_list
    from pilepick.policies.registry import check_distinct_policies

    policies = split_spec_list(text)
    check_distinct_policies("--policies", policies)
    total = episodes * len(policies)
    if total > MAX_EPISODES:
        raise InvalidArgumentError(
            f"--episodes {episodes} x {len(policies)} policies = {total} episodes must be at most {MAX_EPISODES:,}: "
            "every episode's row is kept for results.json; run more as several runs with other --seed values")
    return policies


def run(args: argparse.Namespace) -> int:
    from pilepick.bench.report import markdown_table, write_report
    from pilepick.bench.benchmark import run_benchmark
    from pilepick.bench.episode import BenchConfig

    config = BenchConfig(episodes=args.episodes, policies=bench_policies(args.policies, args.episodes),
                         perception=args.perception, weights=args.weights, difficulty=args.difficulty,
                         robot=args.robot,
                         seed=args.seed, num_objects=args.num_objects, width=args.width, height=args.height,
                         workers=args.workers,
                         objects=None if args.objects is None else str(args.objects.resolve()),
                         subset=class_names(args.classes), allow_duplicates=args.allow_duplicates,
                         **mesh_options(args))
    t0 = time.perf_counter()
    rows = run_benchmark(config, backend=args.backend, address=args.address)
    summaries = write_report(args.out, config, rows, gifs=not args.no_gifs, order_breaks=args.order_breaks)
    print(markdown_table(summaries))
    if args.order_breaks:
        from pilepick.bench.order_breaks import order_breaks_table, summarise_order_breaks

        print("\nwhere the order breaks (picks by their first cause, judged on the ground truth before each pick):\n")
        print(order_breaks_table([summarise_order_breaks(rows, p) for p in config.policies]))
    print(f"\n{len(rows)} episodes in {time.perf_counter() - t0:.0f} s; wrote {args.out}/results.json, results.md, "
          f"success.png{'' if args.no_gifs else ' and one GIF per policy'}")
    return 0
