"""Paired comparison of two benchmark runs on the same episodes.

Two policies (or two perceptions, or two option settings) run on the same seeds meet the same
piles, so their difference is best read episode by episode: most episodes go the same way under
both, and only the episodes where they differ carry evidence. For each rate (``success``,
``order_correct``) this counts the episodes only run A got right and those only run B got right,
and gives the exact two-sided sign test on them (McNemar's exact test: under "no difference"
each differing episode is a fair coin). For each count (picks, unnecessary picks, ...) it gives
the mean per-episode difference B - A with its 95 % normal interval. At 80 episodes the two
unpaired 95 % intervals of a rate are about +-10 points wide; the paired test sees smaller
differences when the runs agree on most episodes.

Episodes are matched by their reset seed; the runs' results files are those ``pilepick bench``
writes (``OUT/results.json``). ``pilepick compare A/results.json B/results.json`` prints the table,
and a note when the runs' :func:`~pilepick.core.provenance.provenance` records differ
(:func:`machines_differ`): rollouts differ in the last bits between CPUs and MuJoCo releases.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import binomtest

from pilepick.bench.report import mean_interval
from pilepick.core.io import read_json
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError

__all__ = ["COUNTS", "RATES", "MeanComparison", "PairedComparison", "RateComparison", "compare_runs",
           "machines_differ", "read_results"]

#: Per-episode scores compared as rates (booleans).
RATES = ("success", "order_correct")
#: Per-episode scores compared as means (counts).
COUNTS = ("num_picks", "unnecessary_picks", "premature_target_picks", "failed_picks")


@dataclass(frozen=True)
class RateComparison:
    """One rate in both runs: ``a`` and ``b`` as fractions in [0, 1]; ``only_a`` / ``only_b``
    the episodes true in that run alone; ``p_value`` the exact two-sided sign test on them
    (1.0 when the runs never differ)."""

    metric: str
    a: float
    b: float
    only_a: int
    only_b: int
    p_value: float


@dataclass(frozen=True)
class MeanComparison:
    """One count in both runs: the means ``a`` and ``b`` and the mean paired difference
    ``diff`` = B - A with its 95 % interval ``ci``."""

    metric: str
    a: float
    b: float
    diff: float
    ci: tuple[float, float]


@dataclass(frozen=True)
class PairedComparison:
    """Run B against run A on ``episodes`` episodes with the same seeds."""

    label_a: str
    label_b: str
    episodes: int
    rates: tuple[RateComparison, ...]
    means: tuple[MeanComparison, ...]

    def table(self) -> str:
        """Both parts as markdown tables."""
        lines = [f"{self.episodes} paired episodes: A = {self.label_a}, B = {self.label_b}", "",
                 "| rate | A | B | only A | only B | sign test p |", "|---|---|---|---|---|---|"]
        for r in self.rates:
            p = f"{r.p_value:.2f}" if r.p_value >= 0.01 else f"{r.p_value:.1e}"
            lines.append(f"| {r.metric} | {r.a:.0%} | {r.b:.0%} | {r.only_a} | {r.only_b} | {p} |")
        lines += ["", "| mean per episode | A | B | B - A [95 %] |", "|---|---|---|---|"]
        for m in self.means:
            lines.append(f"| {m.metric} | {m.a:.2f} | {m.b:.2f} | {m.diff:+.2f} [{m.ci[0]:+.2f}, {m.ci[1]:+.2f}] |")
        return "\n".join(lines)


def read_results(path: Path | str) -> dict[str, Any]:
    """The ``results.json`` of a ``pilepick bench`` run, with its ``config`` and ``episodes``."""
    path = Path(path)
    if not path.is_file():
        raise AssetFileError(f"benchmark results {str(path)!r} not found; `pilepick bench --out DIR` writes "
                             "DIR/results.json")
    data = read_json(path, f"benchmark results {str(path)!r}", dict, "an object with config and episodes")
    episodes = data.get("episodes")
    if not isinstance(episodes, list) or not all(
            isinstance(e, dict) and {"policy", "seed", "scores"} <= set(e) for e in episodes):
        raise CorruptFileError(f"benchmark results {str(path)!r}: 'episodes' must be a list of objects with "
                               "policy, seed and scores")
    return data


def _episodes(results: dict[str, Any], policy: str | None, source: str) -> tuple[str, dict[int, dict]]:
    """(policy, {seed: scores}) of one policy of a run; ``policy`` may be None for a run of one."""
    policies = sorted({e["policy"] for e in results["episodes"]})
    if policy is None:
        if len(policies) != 1:
            raise InvalidArgumentError(f"{source} holds the policies {policies}: name the one to compare")
        policy = policies[0]
    elif policy not in policies:
        raise InvalidArgumentError(f"{source} has no episodes of policy {policy!r}; its policies: {policies}")
    return policy, {int(e["seed"]): e["scores"] for e in results["episodes"] if e["policy"] == policy}


def compare_runs(a: dict[str, Any], b: dict[str, Any], policy_a: str | None = None, policy_b: str | None = None,
                 labels: tuple[str, str] = ("A", "B")) -> PairedComparison:
    """Run ``b`` against run ``a`` (each a :func:`read_results` dict; the same one twice compares
    two of its policies) on the episodes whose seeds both hold.

    Raises InvalidArgumentError when a run holds several policies and none is named, when a named
    policy is missing, or when the runs share no seed. Order scores that are None (a run with
    ``privileged=False``) are left out of that rate.
    """
    name_a, eps_a = _episodes(a, policy_a, f"run {labels[0]}")
    name_b, eps_b = _episodes(b, policy_b, f"run {labels[1]}")
    seeds = sorted(set(eps_a) & set(eps_b))
    if not seeds:
        raise InvalidArgumentError(f"runs {labels[0]} and {labels[1]} share no episode seed: run both with the same "
                                   "--seed and --episodes")
    rates = []
    for metric in RATES:
        pairs = [(eps_a[s][metric], eps_b[s][metric]) for s in seeds
                 if eps_a[s].get(metric) is not None and eps_b[s].get(metric) is not None]
        only_a = sum(bool(x) and not bool(y) for x, y in pairs)
        only_b = sum(bool(y) and not bool(x) for x, y in pairs)
        n = max(len(pairs), 1)
        p = binomtest(only_b, only_a + only_b, 0.5).pvalue if only_a + only_b else 1.0
        rates.append(RateComparison(metric, sum(bool(x) for x, _ in pairs) / n, sum(bool(y) for _, y in pairs) / n,
                                    only_a, only_b, float(p)))
    means = []
    for metric in COUNTS:
        x = np.array([float(eps_a[s][metric]) for s in seeds])
        y = np.array([float(eps_b[s][metric]) for s in seeds])
        diff, low, high = mean_interval(list(y - x))
        means.append(MeanComparison(metric, float(x.mean()), float(y.mean()), diff, (low, high)))
    return PairedComparison(f"{labels[0]} ({name_a})", f"{labels[1]} ({name_b})", len(seeds), tuple(rates),
                            tuple(means))


#: The parts of a run's provenance that change its rollouts (the commit and core count do not).
_MACHINE_KEYS = ("cpu", "cpu_flags")
_LIBRARIES = ("mujoco", "torch", "numpy")


def machines_differ(a: dict[str, Any], b: dict[str, Any]) -> str | None:
    """A one-line note naming what differs between the machines of two runs (CPU model, its vector
    extensions, the MuJoCo, torch and numpy versions; each run's ``provenance``), or None when they
    agree or either run has no provenance (written before it was recorded)."""
    pa, pb = a.get("provenance"), b.get("provenance")
    if not isinstance(pa, dict) or not isinstance(pb, dict):
        return None
    va, vb = pa.get("versions") or {}, pb.get("versions") or {}
    parts = [f"{key} {pa.get(key)!r} / {pb.get(key)!r}" for key in _MACHINE_KEYS if pa.get(key) != pb.get(key)]
    parts += [f"{name} {va.get(name)} / {vb.get(name)}" for name in _LIBRARIES if va.get(name) != vb.get(name)]
    if not parts:
        return None
    return (f"the runs come from different machines or libraries (A / B: {'; '.join(parts)}); episodes can differ "
            "for that alone, so compare runs of one machine")
