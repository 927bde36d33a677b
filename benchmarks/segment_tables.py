"""The paper's Tables 1 and 2 on this project's data, every row fine-tuned from one pretrained trunk.

Table 1: softmax vs softmax_x2 vs relook, trained on the annotated (sim) train split.
Table 2: annotated vs synthetic (2D synthesis from instance images) training, softmax and relook.
Peer: torchvision's stock Mask R-CNN (``maskrcnn``, conv1 .. res4 from the same trunk: it has no
res5) against relook, at equal training wall time.

Every run fine-tunes from ``assets/weights/trunk.pt`` (``pilepick train --init-trunk``), the
stand-in for the paper's ImageNet start: a softmax model trained on sim piles of the 30 catalog
classes the tables do not use (its model card gives the commands). Seeds are paired: seed s gives
every row the same RPN / head initialisation, data order and flips, so the differences
relook - softmax, relook - softmax_x2 and synthetic - annotated are taken seed by seed, as a mean
with a 95 % Student-t interval. Each run is scored on the annotated test split with the paper's
PQ and the authors' variant, at the validation-chosen score threshold and at 0.05.

**Resumable across machines.** Each finished run writes its scores, settings and machine
(:func:`pilepick.core.provenance.provenance`) to ``benchmarks/results/segment_tables/NAME.json``
(a few kB; commit it as it lands, or pass ``--commit``); a run whose file exists is not run
again, and ``--report`` rebuilds the tables from those files alone, in seconds. With ``--commit``
the README's block of the tables (:func:`brief`) is rewritten and committed with each file.
Weights and data stay under ``--work`` (not in git).

    python benchmarks/segment_tables.py --report                      # the tables from the committed results
    python benchmarks/segment_tables.py --readme                      # the README's block from them
    python benchmarks/segment_tables.py --iters 1500 --commit         # run what is missing, one thread, commit each
    python benchmarks/segment_tables.py --iters 1500 --peer --device cuda --jobs 4   # a GPU machine
    python benchmarks/segment_tables.py --work out/tables_smoke --results out/tables_smoke/results \\
        --iters 2 --seeds 0,1 --scenes 30 --classes 3 --trunk W --peer   # a smoke run
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from committed_results import README, commit_files, plural, write_readme_block  # (beside this script)

from pilepick.bench.stats import paired_difference, verdict
from common import run_script  # (beside this script)

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "segment_tables"
TRUNK = ROOT / "assets" / "weights" / "trunk.pt"
TABLE1 = [("softmax", "annotated"), ("softmax_x2", "annotated"), ("relook", "annotated")]
TABLE2 = [("softmax", "annotated"), ("softmax", "synthetic"), ("relook", "annotated"), ("relook", "synthetic")]
PEER = [("maskrcnn", "annotated"), ("relook", "annotated")]
#: The paired differences of each table: (label, row a, row b, the claim about a - b).
T1_PAIRS = [("relook - softmax", ("relook", "annotated"), ("softmax", "annotated"), "positive"),
            ("relook - softmax_x2", ("relook", "annotated"), ("softmax_x2", "annotated"), "positive")]
T2_PAIRS = [("softmax: synthetic - annotated", ("softmax", "synthetic"), ("softmax", "annotated"), "on par"),
            ("relook: synthetic - annotated", ("relook", "synthetic"), ("relook", "annotated"), "on par")]
PEER_PAIRS = [("relook - maskrcnn", ("relook", "annotated"), ("maskrcnn", "annotated"), "positive")]
KEYS = ("mpq", "msq", "mdq", "map", "voc_ap50_amodal", "msq_visible", "msq_occluded")
#: The scorings of every run: (name, PQ variant, score threshold; None = validation-chosen).
SCORINGS = (("paper", "paper", None), ("paper@0.05", "paper", 0.05),
            ("authors", "authors", None), ("authors@0.05", "authors", 0.05))
#: "On par" (table 2) is reproduced when the paired interval lies within +- this many mPQ points:
#: the smallest gap the paper reports as a win (relook - softmax, 14.4 - 13.4 = 1.0).
ON_PAR_MARGIN = 0.010
#: The paper's numbers (mPQ, percent, Tables 1 and 2; shared/reference/authors-code.md), for the report.
PAPER = {("softmax", "annotated"): 13.4, ("softmax_x2", "annotated"): 13.8, ("relook", "annotated"): 14.4,
         ("softmax", "synthetic"): 13.5, ("relook", "synthetic"): 14.2}


@dataclass(frozen=True)
class Run:
    """One training run: a row of a table at one seed."""

    variant: str
    data: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.variant}-{self.data}-s{self.seed}"


# --- running ------------------------------------------------------------------------------------


def pilepick(*args: str, log: Path) -> None:
    """Run one ``pilepick`` command in a subprocess, its output to ``log``; exit on failure."""
    with open(log, "w") as out:
        done = subprocess.run([sys.executable, "-m", "pilepick.cli", *args], stdout=out, stderr=subprocess.STDOUT)
    if done.returncode != 0:
        raise SystemExit(f"pilepick {' '.join(args[:2])} failed (exit {done.returncode}); see {log}")


def ensure_data(work: Path, scenes: int, classes: int) -> tuple[Path, Path]:
    """The tables' annotated piles and instance images (built once): the first ``classes``
    catalog classes, ``scenes`` piles of 8 objects (80 / 10 / 10 split), dataset seed 0."""
    from pilepick.assets import load_catalog

    names = ",".join(load_catalog().names[:classes])
    sim, items = work / "data" / "sim", work / "data" / "items"
    (work / "data").mkdir(parents=True, exist_ok=True)
    if not (sim / "dataset.json").is_file():
        pilepick("dataset", "sim", "--num-scenes", str(scenes), "--out", str(sim), "--classes", names,
                 "--num-objects", str(min(8, classes)), "--no-depth", "--no-progress", "--overwrite",
                 log=work / "data" / "sim.log")
    if not items.is_dir():
        pilepick("dataset", "items", "--out", str(items), "--classes", names, "--no-progress",
                 log=work / "data" / "items.log")
    return sim, items


def train_run(run: Run, args: argparse.Namespace, sim: Path, items: Path, iters: int, probe: bool = False) -> Path:
    """``pilepick train`` for ``run`` from the trunk (resumable); returns its folder.

    A ``probe`` (the peer's timing) validates once, on one image, and checkpoints once, so that its
    ``train_seconds`` is the time of its training steps.
    """
    run_dir = args.work / "runs" / run.name
    run_dir.mkdir(parents=True, exist_ok=True)
    resume = ["--resume"] if (run_dir / "checkpoint.pt").is_file() else ["--overwrite"]
    source = ["--data", str(sim)] if run.data == "annotated" else ["--synthetic", "--items", str(items),
                                                                    "--val", str(sim)]
    schedule = (["--val-every", str(iters), "--val-images", "1", "--checkpoint-every", str(iters)] if probe else
                ["--val-every", str(max(iters // 3, 1)), "--checkpoint-every", str(max(min(100, iters // 4), 1))])
    pilepick("train", "--model", run.variant, *source, "--out", str(run_dir), "--iters", str(iters),
             "--warmup", str(min(100, max(iters // 5, 1))), "--seed", str(run.seed), *schedule,
             "--init-trunk", str(args.trunk), "--threads", str(args.threads), "--device", args.device,
             "--precision", "fp32", "--no-progress", *resume, log=run_dir / "train.log")
    return run_dir


def score_run(run_dir: Path, sim: Path, threads: int) -> dict:
    """The four scorings of ``run_dir/best.pt`` on the annotated test split, and the recall breakdown."""
    import torch

    from pilepick.data.dataset import PileDataset
    from pilepick.segment.breakdown import detection_breakdown
    from pilepick.segment.evaluation import predict_dataset, score_predictions, stored_score_threshold
    from pilepick.segment.weights import load_weights

    torch.set_num_threads(threads)
    model, _, metadata = load_weights(run_dir / "best.pt")
    images = predict_dataset(model, PileDataset(sim, split="test"))
    chosen = stored_score_threshold(metadata)
    scores: dict = {"score_threshold": chosen, "iteration": metadata.get("iteration")}
    for scoring, variant, fixed in SCORINGS:
        result = score_predictions(images, chosen if fixed is None else fixed, variant=variant).overall
        scores[scoring] = {k: getattr(result, k) for k in KEYS} | {
            "classes": {str(c.class_id): round(c.pq, 6) for c in result.classes}}
    kept = [(im.gt, [p for p in im.pred if p.score >= chosen]) for im in images]
    scores["breakdown"] = detection_breakdown(kept).to_dict()
    return scores


def run_one(run: Run, args: argparse.Namespace, sim: Path, items: Path) -> dict:
    """Train and score ``run`` unless its results file exists; write that file (atomically)."""
    from pilepick.core.io import atomic_write_bytes
    from pilepick.core.provenance import provenance

    path = args.results / f"{run.name}.json"
    if path.is_file():
        return json.loads(path.read_text())
    iters = peer_iters(args, sim, items) if run.variant == "maskrcnn" else args.iters
    run_dir = train_run(run, args, sim, items, iters)
    minutes = train_minutes(run_dir)
    record = json.loads((run_dir / "train.json").read_text())
    result = {"run": run.name, "variant": run.variant, "data": run.data, "seed": run.seed, "iters": iters,
              "train_minutes": round(minutes, 2), "threads": args.threads, "device": args.device,
              "trunk": record["init"]["trunk"]["sha256"], "weights_sha256": file_sha256(run_dir / "best.pt"),
              "dataset": {"scenes": args.scenes, "classes": args.classes},
              **score_run(run_dir, sim, args.threads), "provenance": provenance()}
    atomic_write_bytes(path, (json.dumps(result, indent=1) + "\n").encode())
    paper = result["paper"]
    print(f"{run.name}: mPQ {100 * paper['mpq']:.1f} (authors {100 * result['authors']['mpq']:.1f}), "
          f"{iters} iterations, {minutes:.1f} min", flush=True)
    if args.commit:
        commit_files([path, *update_readme(args.results)], f"segment_tables: {run.name} (mPQ {100 * paper['mpq']:.1f})")
    return result


def train_minutes(run_dir: Path) -> float:
    """The run's training time over all the sessions that resumed it, minutes (``last.pt``'s
    ``train_seconds``)."""
    from pilepick.segment.weights import read_weights_metadata

    return float(read_weights_metadata(run_dir / "last.pt")["train_seconds"]) / 60


def peer_iters(args: argparse.Namespace, sim: Path, items: Path) -> int:
    """The peer's iterations at relook's training wall time: ``--iters`` x (relook's seconds per
    iteration / the peer's), both timed here, one after the other, over ``PROBE`` training steps
    from the trunk (each probe's ``train_seconds``: no start-up, validation or checkpoints), once
    (``peer_timing.json`` keeps them)."""
    path = args.results / "peer_timing.json"
    if not path.is_file():
        probe = argparse.Namespace(**{**vars(args), "work": args.work / "probe"})
        per_iter = {variant: round(60 * train_minutes(train_run(Run(variant, "annotated", 0), probe, sim, items,
                                                                PROBE, probe=True)) / PROBE, 4)
                    for variant in ("relook", "maskrcnn")}
        from pilepick.core.io import atomic_write_bytes
        from pilepick.core.provenance import provenance

        timing = {"probe_iters": PROBE, "seconds_per_iter": per_iter, "provenance": provenance()}
        atomic_write_bytes(path, (json.dumps(timing, indent=1) + "\n").encode())
        if args.commit:
            commit_files([path], "segment_tables: the peer's timing probe")
    timing = json.loads(path.read_text())["seconds_per_iter"]
    return max(1, round(args.iters * timing["relook"] / timing["maskrcnn"]))


PROBE = 50


def file_sha256(path: Path) -> str:
    """sha256 of a file's bytes (what benchmarks/picking_table.py checks a run's weights against)."""
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


# --- the report ---------------------------------------------------------------------------------


def load_results(results: Path) -> dict[Run, dict]:
    """Every finished run's results file under ``results``."""
    out = {}
    for path in sorted(results.glob("*-s*.json")):
        data = json.loads(path.read_text())
        out[Run(data["variant"], data["data"], int(data["seed"]))] = data
    return out


def _seeds(results: dict[Run, dict], rows: list[tuple[str, str]]) -> list[int]:
    """The seeds every row of ``rows`` has finished."""
    sets = [{r.seed for r in results if (r.variant, r.data) == row} for row in rows]
    return sorted(set.intersection(*sets)) if sets else []


def table(title: str, rows: list[tuple[str, str]], results: dict[Run, dict], scoring: str) -> str:
    """Mean +- std (population std over the seeds) of every key, in percent, for one scoring."""
    seeds = _seeds(results, rows)
    head = "| model | training data | " + " | ".join(KEYS) + " | iterations | min/run | paper mPQ |"
    lines = [f"**{title}**, {scoring} (mean +- std over seeds {seeds}, percent)", "", head,
             "|" + "---|" * (len(KEYS) + 5)]
    if not seeds:
        return f"**{title}**, {scoring}\n\n(no seed has finished every row yet)"
    for row in rows:
        runs = [results[Run(*row, s)] for s in seeds]
        cells = [f"{100 * np.mean([r[scoring][k] for r in runs]):.1f} +- {100 * np.std([r[scoring][k] for r in runs]):.1f}"
                 for k in KEYS]
        iters = sorted({r["iters"] for r in runs})
        minutes = np.mean([r["train_minutes"] for r in runs])
        paper = PAPER.get(row, "")
        lines.append(f"| {row[0]} | {row[1]} | " + " | ".join(cells) +
                     f" | {','.join(map(str, iters))} | {minutes:.0f} | {paper} |")
    return "\n".join(lines)


def differences(pairs: list[tuple[str, tuple[str, str], tuple[str, str], str]], results: dict[Run, dict],
                key: str = "mpq", scorings: tuple[tuple[str, str, float | None], ...] = SCORINGS) -> list[str]:
    """A line per pair and scoring ``a - b: mean [low, high]`` (percentage points), and the verdict
    on the paper's PQ and the authors' (at the validation-chosen threshold)."""
    lines = []
    for label, a, b, expect in pairs:
        seeds = _seeds(results, [a, b])
        if not seeds:
            lines.append(f"- {label}: no paired seed yet")
            continue
        cells, verdicts = [], []
        for scoring, variant, fixed in scorings:
            mean, low, high = paired_difference([results[Run(*a, s)][scoring][key] for s in seeds],
                                                [results[Run(*b, s)][scoring][key] for s in seeds])
            cells.append(f"{scoring} {100 * mean:+.1f} [{100 * low:+.1f}, {100 * high:+.1f}]")
            if fixed is None:
                measure = f"{variant} PQ" if key == "mpq" else key  # mAP is the same under both PQ variants
                verdicts.append(f"{measure}: {verdict(low, high, expect, ON_PAR_MARGIN)}")
        lines.append(f"- {label}, {key} (paired over seeds {seeds}, points, 95 % interval): " + "; ".join(cells))
        lines.append("  - verdict: " + "; ".join(verdicts))
    return lines


def peer_differences(results: dict[Run, dict], scorings: tuple[tuple[str, str, float | None], ...]) -> list[str]:
    """relook - maskrcnn on mPQ under ``scorings``, then on mAP (one number: the first scoring's)."""
    return [*differences(PEER_PAIRS, results, scorings=scorings),
            *differences(PEER_PAIRS, results, key="map", scorings=scorings[:1])]


def provenance_lines(results: dict[Run, dict]) -> list[str]:
    """Which machines and how much training time the results hold."""
    cpus: dict[str, int] = {}
    for data in results.values():
        cpu = data["provenance"]["cpu"] + " (" + ", ".join(data["provenance"]["cpu_flags"]) + ")"
        cpus[cpu] = cpus.get(cpu, 0) + 1
    minutes = sum(d["train_minutes"] for d in results.values())
    trunks = sorted({d["trunk"][:12] for d in results.values()})
    return [f"{plural(len(results), 'run')}, {minutes / 60:.1f} h of training in all; trunk sha256 {', '.join(trunks)}; "
            "machines: " + "; ".join(f"{cpu}: {plural(n, 'run')}" for cpu, n in sorted(cpus.items()))]



def report(results: dict[Run, dict], peer: bool = True) -> str:
    """Both tables (paper and authors' PQ), the paired differences with verdicts, and the peer."""
    if not results:
        return "no finished run yet"
    parts = provenance_lines(results)
    for scoring in ("paper", "authors"):
        parts.append(table("Table 1: mask loss and relook, trained on annotated sim piles", TABLE1, results, scoring))
    parts.append("\n".join(differences(T1_PAIRS, results)))
    for scoring in ("paper", "authors"):
        parts.append(table("Table 2: annotated vs synthetic training data", TABLE2, results, scoring))
    parts.append("\n".join(differences(T2_PAIRS, results)))
    if peer and any(r.variant == "maskrcnn" for r in results):
        for scoring in ("paper", "authors"):
            parts.append(table("Peer: torchvision's stock Mask R-CNN vs relook, equal training wall time", PEER,
                               results, scoring))
        parts.append("\n".join(peer_differences(results, SCORINGS)))
    return "\n\n".join(parts)


#: The README's block of these tables (``committed_results.write_readme_block``).
README_BLOCK = "segment_tables"
#: The brief report's scorings: each PQ variant at the validation-chosen threshold.
CHOSEN = tuple(s for s in SCORINGS if s[2] is None)


#: The brief report's heading of the peer's differences: what its empty occluded masks score.
PEER_NOTE = ("The peer, occlusion-blind (its occluded masks are empty, which the paper's PQ scores IoU 1 on "
             "every unoccluded object):")
#: Every row once, for the brief report: Table 1's, Table 2's synthetic rows, the peer.
BRIEF_ROWS = TABLE1 + [("softmax", "synthetic"), ("relook", "synthetic"), ("maskrcnn", "annotated")]


def _mean_std(values: list[float]) -> str:
    """``"41.8"`` for one value, ``"41.8 +- 1.2"`` (population std) for more, in percent."""
    return f"{100 * values[0]:.1f}" if len(values) == 1 else f"{100 * np.mean(values):.1f} +- {100 * np.std(values):.1f}"


def brief_table(results: dict[Run, dict]) -> str:
    """Each row's test mPQ (both PQ variants) and mAP, mean +- std in percent over the seeds that
    row has finished (the paired differences use the seeds both rows have)."""
    lines = ["| model | training data | mPQ | mPQ, authors' PQ | mAP | paper's mPQ | seeds | iterations | min/run |",
             "|---|---|---|---|---|---|---|---|---|"]
    for row in BRIEF_ROWS:
        runs = [results[r] for r in sorted(results, key=lambda r: r.seed) if (r.variant, r.data) == row]
        paper = PAPER.get(row, "")
        if not runs:
            lines.append(f"| {row[0]} | {row[1]} | (not run yet) | | | {paper} | | | |")
            continue
        cells = [_mean_std([r[scoring][key] for r in runs]) for scoring, key in
                 (("paper", "mpq"), ("authors", "mpq"), ("paper", "map"))]
        lines.append(f"| {row[0]} | {row[1]} | " + " | ".join(cells) + f" | {paper} | "
                     f"{','.join(str(r['seed']) for r in runs)} | {','.join(sorted({str(r['iters']) for r in runs}))} | "
                     f"{np.mean([r['train_minutes'] for r in runs]):.0f} |")
    return "\n".join(lines)


def brief(results: dict[Run, dict]) -> str:
    """The README's block: every row in one table, then each claim's paired difference and verdict,
    and where and how long the runs trained."""
    if not results:
        return "(no run has finished yet)"
    return "\n\n".join([
        provenance_lines(results)[0] + ". The annotated test split, percent; the peer is torchvision's stock "
        "Mask R-CNN (conv1-res4 from the trunk) at relook's training wall time.",
        brief_table(results),
        "\n".join(["Table 1, relook beats the plain masks:", *differences(T1_PAIRS, results, scorings=CHOSEN)]),
        "\n".join(["Table 2, synthetic images are on par with annotated ones:",
                   *differences(T2_PAIRS, results, scorings=CHOSEN)]),
        "\n".join([PEER_NOTE, *peer_differences(results, CHOSEN)])])


def update_readme(results: Path) -> list[Path]:
    """Rewrite the README's block from ``results`` when they are the committed ones; the README's
    path when it changed (to commit with the results), else nothing."""
    if results.resolve() != RESULTS.resolve():
        return []
    return [README] if write_readme_block(README_BLOCK, brief(load_results(results))) else []


# --- the command line ---------------------------------------------------------------------------


def wanted_runs(seeds: list[int], peer: bool) -> list[Run]:
    """Every run, a table at a time and seed by seed within it: Table 1 at every seed first (the
    picking table waits for its median seeds), then Table 2's synthetic rows, then the peer."""
    stages = [[("relook", "annotated"), ("softmax", "annotated"), ("softmax_x2", "annotated")],
              [("relook", "synthetic"), ("softmax", "synthetic")]] + ([[("maskrcnn", "annotated")]] if peer else [])
    return [Run(v, d, s) for rows in stages for s in seeds for v, d in rows]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--report", action="store_true", help="print the tables from the results files and stop")
    parser.add_argument("--readme", action="store_true",
                        help="rewrite the README's tables from the committed results and stop")
    parser.add_argument("--results", type=Path, default=RESULTS, help=f"results folder (default {RESULTS})")
    parser.add_argument("--work", type=Path, default=Path("out/segment_tables"), help="data and runs (not in git)")
    parser.add_argument("--trunk", type=Path, default=TRUNK, help="the pretrained trunk (default assets/weights/trunk.pt)")
    parser.add_argument("--iters", type=int, default=1500, help="fine-tuning iterations per run (default 1500)")
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated seeds (default 0,1,2)")
    parser.add_argument("--scenes", type=int, default=600, help="sim piles (80/10/10 split; default 600)")
    parser.add_argument("--classes", type=int, default=10, help="the first N catalog classes (default 10)")
    parser.add_argument("--peer", action="store_true", help="also train the stock Mask R-CNN peer (maskrcnn)")
    parser.add_argument("--only", default=None, help="run only these runs (comma-separated names, e.g. relook-annotated-s0)")
    parser.add_argument("--jobs", type=int, default=1, help="runs at a time (default 1)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads per run (default 1)")
    parser.add_argument("--device", default="cpu", help="training device (default cpu; scoring stays on the CPU)")
    parser.add_argument("--commit", action="store_true", help="git-commit each results file as it lands")
    args = parser.parse_args()
    if args.report:
        print(report(load_results(args.results)))
        return 0
    if args.readme:
        print("README updated" if update_readme(RESULTS) else "README already up to date")
        return 0
    cores = os.cpu_count() or 1
    if not 1 <= args.jobs * args.threads <= cores:
        parser.error(f"--jobs {args.jobs} x --threads {args.threads} must be between 1 and the {cores} cores")
    if not args.trunk.is_file():
        parser.error(f"no trunk at {args.trunk}: build it first (assets/weights/MODEL_CARD.md, 'The trunk')")
    args.results.mkdir(parents=True, exist_ok=True)
    seeds = [int(s) for s in args.seeds.split(",")]
    runs = wanted_runs(seeds, args.peer)
    if args.only:
        names = set(args.only.split(","))
        unknown = names - {r.name for r in runs}
        if unknown:
            parser.error(f"--only: unknown runs {sorted(unknown)}; expected names like {runs[0].name} of --seeds "
                         f"{args.seeds}{'' if args.peer else ' (maskrcnn runs need --peer)'}")
        runs = [r for r in runs if r.name in names]
    sim, items = ensure_data(args.work, args.scenes, args.classes)
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(run_one, run, args, sim, items) for run in runs]
        try:
            for future in futures:
                future.result()
        except BaseException:  # a failed run stops the rest (SystemExit names its log)
            pool.shutdown(cancel_futures=True)
            raise
    print(report(load_results(args.results), peer=args.peer))
    return 0


if __name__ == "__main__":
    run_script(main)
