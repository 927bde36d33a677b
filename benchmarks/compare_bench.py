"""Paired comparison of two `pilepick bench` runs on the same seeds (sign tests and mean differences).

    python benchmarks/compare_bench.py out/bench_a/results.json out/bench_b/results.json
    python benchmarks/compare_bench.py out/bench/results.json out/bench/results.json --policy-a greedy --policy-b occlusion

Episodes are matched by seed (:mod:`pilepick.bench.compare` says what is tested); run both with the
same ``--seed`` and ``--episodes``. A run of several policies needs ``--policy-a`` / ``--policy-b``.
"""

from __future__ import annotations

import argparse

from pilepick.bench.compare import compare_runs, read_results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", help="results.json of run A")
    parser.add_argument("b", help="results.json of run B")
    parser.add_argument("--policy-a", default=None, help="policy of run A (needed when it ran several)")
    parser.add_argument("--policy-b", default=None, help="policy of run B (needed when it ran several)")
    args = parser.parse_args()
    comparison = compare_runs(read_results(args.a), read_results(args.b), args.policy_a, args.policy_b,
                              labels=(args.a, args.b))
    print(comparison.table())


if __name__ == "__main__":
    main()
