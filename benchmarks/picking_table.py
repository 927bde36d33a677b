"""The picking table: does relook help a robot pick in order?

The paper could only show its occlusion-aware picking; this measures it. Each Table 1 model of
``benchmarks/segment_tables.py`` (softmax, softmax_x2, relook, trained on annotated piles of the
tables' 10 classes) drives the bench at the seed whose test mPQ is the median of its seeds, beside
the oracle, with the occlusion-aware and the greedy policy, on the same piles: 80 episodes, the
arm, occluded targets (>= 30 % at the start), piles of 8 objects drawn from the tables' 10 classes,
reset seeds 7000-7079 (a range no policy, threshold or model was tuned on).

It prints success and order-correct rates with 95 % Wilson intervals, and the paired
episode-by-episode differences in order-correct (relook - softmax, relook - softmax_x2, and the
oracle's headroom over relook) with the exact sign test on the episodes where they differ
(:func:`pilepick.bench.compare.compare_runs`).

**Resumable across machines.** Each (perception, policy) unit writes its episodes' scores and its
machine to ``benchmarks/results/picking_table/PERCEPTION-POLICY.json`` (a few tens of kB; ``--commit``
commits each as it lands, with the README's block rewritten from them, :func:`brief`); a unit whose
file exists is not run again, and ``--report`` rebuilds the table from those files alone.

The models' weights are float16 copies committed under ``assets/weights/tables/`` by ``--ship``,
which picks each row's median seed from the committed Table 1 results and checks the trained
file's sha256 against the one its results recorded. It ships each model once its median is known
and its weights are on this machine (a median trained on an earlier machine must be retrained).

    python benchmarks/picking_table.py --report     # the table from the committed results
    python benchmarks/picking_table.py --readme     # the README's block from them
    python benchmarks/picking_table.py --ship --commit   # the median-seed weights, float16, into assets/weights/tables
    python benchmarks/picking_table.py --commit     # run the missing units (all cores), commit each
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

from committed_results import README, commit_files, plural, write_readme_block  # (beside this script)
from common import run_script  # (beside this script)

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "picking_table"
TABLE_RESULTS = ROOT / "benchmarks" / "results" / "segment_tables"
WEIGHTS = ROOT / "assets" / "weights" / "tables"
MODELS = ("softmax", "softmax_x2", "relook")  # Table 1's rows, all trained on annotated piles
MIN_SEEDS = 3  # a model's median seed is chosen, and its units run, once it has this many
PERCEPTIONS = ("oracle",) + MODELS
POLICIES = ("occlusion", "greedy")
#: Paired order-correct differences of the report: (label, run A, run B); B - A is reported.
PAIRS = (("relook - softmax", "softmax", "relook"), ("relook - softmax_x2", "softmax_x2", "relook"),
         ("oracle - relook", "relook", "oracle"))


@dataclass(frozen=True)
class Setting:
    """The bench settings every unit shares (the piles are the same for every unit)."""

    episodes: int = 80
    seed: int = 7000
    num_objects: int = 8
    classes: int = 10  # the first N catalog classes: the tables' (segment_tables.py --classes)
    difficulty: str = "occluded"
    robot: str = "arm"


# --- the models ---------------------------------------------------------------------------------


def table1_runs(table_results: Path) -> dict[str, dict[int, dict]]:
    """Each Table 1 model's committed results, by seed."""
    by_model: dict[str, dict[int, dict]] = {m: {} for m in MODELS}
    for path in sorted(table_results.glob("*-annotated-s*.json")):
        data = json.loads(path.read_text())
        if data["variant"] in by_model:
            by_model[data["variant"]][int(data["seed"])] = data
    return by_model


def median_run(runs: dict[int, dict]) -> dict:
    """The results (``runs``: by seed) at the seed whose test mPQ (paper PQ, validation-chosen
    threshold) is the median; the lower median for an even count, ties ranked by seed."""
    ranked = sorted(runs, key=lambda s: (runs[s]["paper"]["mpq"], s))
    return runs[ranked[(len(ranked) - 1) // 2]]


def median_runs(table_results: Path, models: tuple[str, ...] = MODELS) -> dict[str, dict]:
    """Each of ``models``' results at its median-mPQ seed among the seeds it has finished
    (:func:`median_run`), the rule ``--ship`` uses.

    Raises SystemExit naming the models with fewer than :data:`MIN_SEEDS` seeds.
    """
    by_model = table1_runs(table_results)
    short = {m: sorted(by_model[m]) for m in models if len(by_model[m]) < MIN_SEEDS}
    if short:
        raise SystemExit(f"Table 1 in {table_results} has fewer than {MIN_SEEDS} seeds of " +
                         ", ".join(f"{m} ({seeds})" for m, seeds in short.items()) +
                         f"; the picking table needs {MIN_SEEDS}: run benchmarks/segment_tables.py first")
    return {m: median_run(by_model[m]) for m in models}


def shipped_weights(run: dict) -> Path:
    return WEIGHTS / f"{run['run']}.pt"


def is_shipped(run: dict) -> bool:
    """Whether ``assets/weights/tables/`` holds the float16 copy of exactly the file ``run`` was scored on."""
    from pilepick.segment.weights import read_weights_metadata

    path = shipped_weights(run)
    return path.is_file() and read_weights_metadata(path).get("half_of", {}).get("sha256") == run.get("weights_sha256")


def ship(table_results: Path, work: Path) -> tuple[list[Path], list[str]]:
    """Write the float16 copy of each Table 1 model's median run's ``best.pt`` (from
    ``segment_tables.py``'s ``--work``) to ``assets/weights/tables/``, after checking its sha256
    against its results, for every model with :data:`MIN_SEEDS` or more seeds whose copy is not shipped yet.

    A model ships as soon as its median is known (the median over its own seeds) and its weights
    are on this machine, so a model whose last seed ran here needs no retraining; the copy of its
    earlier median, if any, is removed. Returns the files written or removed and the models not
    shipped yet (each with a printed line saying what it waits for).
    """
    from pilepick.segment.weights import half_copy

    written, missing = [], []
    for model, runs in table1_runs(table_results).items():
        if len(runs) < MIN_SEEDS:
            print(f"{model}: {plural(len(runs), 'seed')} {sorted(runs)}; its median waits for {MIN_SEEDS}")
            missing.append(f"{model} (Table 1 seeds)")
            continue
        run = median_run(runs)
        if is_shipped(run):
            print(f"{model}: {run['run']} is shipped ({shipped_weights(run)})")
            continue
        source = work / "runs" / run["run"] / "best.pt"
        if not source.is_file():
            print(f"{model}: the median run {run['run']}'s weights {source} are not on this machine; retrain it "
                  f"(move {table_results / (run['run'] + '.json')} aside and run benchmarks/segment_tables.py "
                  f"--only {run['run']}; the same CPU gives the same file)")
            missing.append(f"{model} ({run['run']})")
            continue
        digest = hashlib.sha256(source.read_bytes()).hexdigest()
        if run.get("weights_sha256") not in (None, digest):
            raise SystemExit(f"{source} (sha256 {digest[:12]}) is not the file {run['run']}'s results were scored "
                             f"on ({run['weights_sha256'][:12]})")
        written.append(half_copy(source, shipped_weights(run)))
        print(f"{model}: {run['run']} (test mPQ {100 * run['paper']['mpq']:.1f}) -> {written[-1]}")
        for old in sorted(set(WEIGHTS.glob(f"{model}-annotated-s*.pt")) - {written[-1]}):  # an earlier median's
            old.unlink()
            written.append(old)
            print(f"{model}: removed {old}, no longer its median run")
    return written, missing


# --- running ------------------------------------------------------------------------------------


def unit_name(perception: str, policy: str) -> str:
    return f"{perception}-{policy}"


def class_names(setting: Setting) -> tuple[str, ...]:
    from pilepick.assets import load_catalog

    return tuple(load_catalog().names[:setting.classes])


def run_unit(perception: str, policy: str, setting: Setting, results: Path, workers: int | None,
             models: dict[str, dict], commit: bool) -> dict:
    """Bench one (perception, policy) unit unless its results file exists and ran the model's
    current median run (``models``); write it atomically. A unit of an earlier median (Table 1
    gained seeds since) runs again."""
    from pilepick.bench.benchmark import run_benchmark
    from pilepick.bench.episode import BenchConfig
    from pilepick.core.io import atomic_write_bytes
    from pilepick.core.provenance import provenance

    path = results / f"{unit_name(perception, policy)}.json"
    model = None if perception == "oracle" else models[perception]
    if path.is_file():
        done = json.loads(path.read_text())
        if model is None or done["model"]["run"] == model["run"]:
            return done
        print(f"{path.name} ran {done['model']['run']}, but {perception}'s median run is now {model['run']}: "
              "running it again", flush=True)
    weights = None if model is None else shipped_weights(model)
    if weights is not None and not weights.is_file():
        raise SystemExit(f"{weights} is missing: run benchmarks/picking_table.py --ship first")
    config = BenchConfig(episodes=setting.episodes, policies=(policy,),
                         perception="oracle" if model is None else "relook",
                         weights=None if weights is None else str(weights), difficulty=setting.difficulty,
                         robot=setting.robot, seed=setting.seed, num_objects=setting.num_objects,
                         subset=class_names(setting), workers=workers)
    t0 = time.perf_counter()
    rows = run_benchmark(config)
    minutes = (time.perf_counter() - t0) / 60
    result = {"perception": perception, "policy": policy, "setting": setting.__dict__,
              "model": None if model is None else {"run": model["run"], "test_mpq": model["paper"]["mpq"],
                                                   "weights": weights.name,  # type: ignore[union-attr]
                                                   "sha256": hashlib.sha256(weights.read_bytes()).hexdigest()},  # type: ignore[union-attr]
              "minutes": round(minutes, 2), "workers": workers,
              "episodes": [{"policy": r.policy, "seed": r.seed, "target": r.target,
                            "initial_occlusion": round(r.initial_occlusion, 4), "scores": r.scores} for r in rows],
              "provenance": provenance()}
    atomic_write_bytes(path, (json.dumps(result, indent=1) + "\n").encode())
    line = summary_line(result)
    print(line, flush=True)
    if commit:
        commit_files([path, *update_readme(results)], f"picking_table: {line}")
    return result


# --- the report ---------------------------------------------------------------------------------


def load_units(results: Path) -> dict[tuple[str, str], dict]:
    """Every finished unit under ``results``, by (perception, policy)."""
    units = {}
    for path in sorted(results.glob("*.json")):
        data = json.loads(path.read_text())
        units[(data["perception"], data["policy"])] = data
    return units


def rate_cells(unit: dict) -> tuple[str, str]:
    """``("99% [93%, 100%]", ...)``: success and order-correct of a unit with 95 % Wilson intervals."""
    from pilepick.bench.report import wilson_interval

    cells = []
    for key in ("success", "order_correct"):
        k, n = sum(bool(e["scores"][key]) for e in unit["episodes"]), len(unit["episodes"])
        low, high = wilson_interval(k, n)
        cells.append(f"{k / n:.0%} [{low:.0%}, {high:.0%}]")
    return cells[0], cells[1]


def summary_line(unit: dict) -> str:
    success, order = rate_cells(unit)
    return (f"{unit['perception']} + {unit['policy']}: success {success}, order_correct {order} "
            f"({len(unit['episodes'])} episodes)")


def per_episode(unit: dict, key: str) -> float:
    """The mean over a unit's episodes of the score ``key`` (a count per episode)."""
    return sum(e["scores"][key] for e in unit["episodes"]) / len(unit["episodes"])


def table(units: dict[tuple[str, str], dict]) -> str:
    """Success and order-correct with Wilson intervals, one row per (perception, policy), with the
    picks per episode and the two order errors' counts per episode (``unnecessary_picks``: objects
    picked that did not occlude the target; ``premature_target_picks``: the target picked while
    still occluded)."""
    lines = ["| perception | weights (test mPQ) | policy | success | order correct | picks | unnecessary | "
             "premature target | episodes |",
             "|---|---|---|---|---|---|---|---|---|"]
    for perception in PERCEPTIONS:
        for policy in POLICIES:
            unit = units.get((perception, policy))
            if unit is None:
                lines.append(f"| {perception} | | {policy} | (not run yet) | | | | | |")
                continue
            model = unit["model"]
            weights = "exact masks" if model is None else f"{model['run']} ({100 * model['test_mpq']:.1f})"
            cells = rate_cells(unit)
            counts = " | ".join(f"{per_episode(unit, key):.2f}"
                                for key in ("num_picks", "unnecessary_picks", "premature_target_picks"))
            lines.append(f"| {perception} | {weights} | {policy} | {cells[0]} | {cells[1]} | {counts} | "
                         f"{len(unit['episodes'])} |")
    return "\n".join(lines)


def paired(units: dict[tuple[str, str], dict]) -> list[str]:
    """Per policy and pair: order-correct B - A on the shared episodes, the episodes only A / only
    B kept the order in, and the sign test's p-value."""
    from pilepick.bench.compare import compare_runs

    lines = ["| policy | order correct, B - A | A | B | only A | only B | sign test p | episodes |",
             "|---|---|---|---|---|---|---|---|"]
    for policy in POLICIES:
        for label, a, b in PAIRS:
            if (a, policy) not in units or (b, policy) not in units:
                lines.append(f"| {policy} | {label}: (not run yet) | | | | | | |")
                continue
            comparison = compare_runs(units[(a, policy)], units[(b, policy)], labels=(a, b))
            rate = next(r for r in comparison.rates if r.metric == "order_correct")
            p = f"{rate.p_value:.2f}" if rate.p_value >= 0.01 else f"{rate.p_value:.1e}"
            lines.append(f"| {policy} | {label}: {100 * (rate.b - rate.a):+.1f} points | {rate.a:.0%} | {rate.b:.0%} | "
                         f"{rate.only_a} | {rate.only_b} | {p} | {comparison.episodes} |")
    return lines


def machines(units: dict[tuple[str, str], dict]) -> str:
    cpus: dict[str, int] = {}
    for unit in units.values():
        cpu = unit["provenance"]["cpu"] + " (" + ", ".join(unit["provenance"]["cpu_flags"]) + ")"
        cpus[cpu] = cpus.get(cpu, 0) + 1
    minutes = sum(u["minutes"] for u in units.values())
    return (f"{plural(len(units), 'unit')}, {minutes / 60:.1f} h of benching in all; machines: "
            + "; ".join(f"{cpu}: {plural(n, 'unit')}" for cpu, n in sorted(cpus.items())))


def report(units: dict[tuple[str, str], dict]) -> str:
    if not units:
        return "no finished unit yet"
    settings = {json.dumps(u["setting"], sort_keys=True) for u in units.values()}
    if len(settings) > 1:
        raise SystemExit(f"the units were run with different settings ({sorted(settings)}); their piles differ")
    setting = next(iter(units.values()))["setting"]
    head = (f"Picking with each Table 1 model (its median-mPQ seed) and the oracle: {setting['episodes']} episodes, "
            f"{setting['robot']}, {setting['difficulty']} targets, {setting['num_objects']} objects of the tables' "
            f"{setting['classes']} classes, seeds {setting['seed']}-{setting['seed'] + setting['episodes'] - 1} "
            "(never tuned on)")
    return "\n\n".join([head, machines(units), table(units),
                        "Paired episode by episode (B - A, exact two-sided sign test on the differing episodes):",
                        "\n".join(paired(units))])


#: The README's block of this table (``committed_results.write_readme_block``).
README_BLOCK = "picking_table"


def brief(units: dict[tuple[str, str], dict]) -> str:
    """The README's block: the machines, the table and the paired differences."""
    if not units:
        return "(no unit has finished yet)"
    return "\n\n".join([machines(units) + ".", table(units), "Paired episode by episode (B - A, exact two-sided "
                         "sign test on the differing episodes):", "\n".join(paired(units))])


def update_readme(results: Path) -> list[Path]:
    """Rewrite the README's block from ``results`` when they are the committed ones; the README's
    path when it changed (to commit with the results), else nothing."""
    if results.resolve() != RESULTS.resolve():
        return []
    return [README] if write_readme_block(README_BLOCK, brief(load_units(results))) else []


# --- the command line ---------------------------------------------------------------------------


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--report", action="store_true", help="print the table from the results files and stop")
    parser.add_argument("--readme", action="store_true",
                        help="rewrite the README's table from the committed results and stop")
    parser.add_argument("--ship", action="store_true",
                        help="write the median-seed weights of each Table 1 model, float16, to assets/weights/tables")
    parser.add_argument("--results", type=Path, default=RESULTS, help=f"results folder (default {RESULTS})")
    parser.add_argument("--table-results", type=Path, default=TABLE_RESULTS,
                        help=f"segment_tables.py's results (default {TABLE_RESULTS})")
    parser.add_argument("--work", type=Path, default=Path("out/segment_tables"),
                        help="segment_tables.py's --work, where --ship finds the trained weights")
    parser.add_argument("--only", default=None, help="run only these units (comma-separated, e.g. relook-occlusion)")
    parser.add_argument("--workers", type=int, default=None, help="bench worker processes (default: all cores)")
    parser.add_argument("--episodes", type=int, default=Setting.episodes,
                        help=f"episodes per unit (default {Setting.episodes}; fewer for a smoke run, with --results)")
    parser.add_argument("--commit", action="store_true", help="git-commit each results file as it lands (with --ship, the weights written)")
    args = parser.parse_args()
    if args.report:
        print(report(load_units(args.results)))
        return 0
    if args.readme:
        print("README updated" if update_readme(RESULTS) else "README already up to date")
        return 0
    if args.ship:
        written, missing = ship(args.table_results, args.work)
        if written and args.commit:
            commit_files(written, "picking_table: ship " + ", ".join(p.stem for p in written if p.is_file()) +
                         " (float16)" + "".join(f", remove {p.stem}" for p in written if not p.is_file()))
        if missing:
            raise SystemExit(f"not shipped yet: {', '.join(missing)}")
        return 0
    cores = os.cpu_count() or 1
    if args.workers is not None and not 1 <= args.workers <= cores:
        parser.error(f"--workers {args.workers} must be between 1 and the {cores} cores")
    if not 1 <= args.episodes <= Setting.episodes:
        parser.error(f"--episodes {args.episodes} must be between 1 and {Setting.episodes}")
    wanted = [(p, q) for p in PERCEPTIONS for q in POLICIES]
    if args.only:
        names = set(args.only.split(","))
        unknown = names - {unit_name(*u) for u in wanted}
        if unknown:
            parser.error(f"--only: unknown units {sorted(unknown)}; expected PERCEPTION-POLICY of {PERCEPTIONS} x "
                         f"{POLICIES}")
        wanted = [u for u in wanted if unit_name(*u) in names]
    # the oracle's units need no model: they run before Table 1 is done; a model's, once it has MIN_SEEDS
    models = median_runs(args.table_results, tuple(sorted({p for p, _ in wanted} - {"oracle"})))
    args.results.mkdir(parents=True, exist_ok=True)
    for perception, policy in wanted:
        run_unit(perception, policy, Setting(episodes=args.episodes), args.results, args.workers, models, args.commit)
    print(report(load_units(args.results)))
    return 0


if __name__ == "__main__":
    run_script(main)
