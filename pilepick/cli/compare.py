"""``pilepick compare``: two ``pilepick bench`` runs on the same seeds, episode by episode (sign
tests on the episodes where they differ, mean paired differences of the counts)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="compare two pilepick bench runs episode by episode (paired sign tests)",
                       description="Pair the episodes of two `pilepick bench` runs by seed and test where they "
                                   "differ (pilepick.bench.compare). Run both with the same --seed and --episodes; "
                                   "one run of several policies compares two of them by naming both.")
    p.add_argument("a", type=Path, help="run A: its results.json (or the --out folder holding it)")
    p.add_argument("b", type=Path, help="run B: its results.json (or the --out folder holding it)")
    p.add_argument("--policy-a", default=None, help="the policy of run A (needed when it ran several)")
    p.add_argument("--policy-b", default=None, help="the policy of run B (needed when it ran several)")
    p.set_defaults(func=run)


def results_path(path: Path) -> Path:
    """``path``, or ``path/results.json`` for a folder (what ``pilepick bench --out`` names)."""
    return path / "results.json" if path.is_dir() else path


def run(args: argparse.Namespace) -> int:
    from pilepick.bench.compare import compare_runs, machines_differ, read_results

    a, b = results_path(args.a), results_path(args.b)
    results_a, results_b = read_results(a), read_results(b)
    comparison = compare_runs(results_a, results_b, args.policy_a, args.policy_b, labels=(str(a), str(b)))
    print(comparison.table())
    note = machines_differ(results_a, results_b)
    if note is not None:
        print(f"\nnote: {note}")
    return 0
