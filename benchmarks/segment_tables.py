"""Reproduce the paper's two segmentation tables on our data, with a small CPU configuration.

The smaller configuration: the CPU preset (ResNet-18 C4 at half width, 320x240), ``--iters``
iterations at batch 2 on one thread, and the first ``--classes`` catalog classes (10 by default),
so that a from-scratch run learns something in about 10 minutes.

Table 1: softmax vs softmax_x2 vs relook, trained on the annotated (sim) train split.
Table 2: annotated vs synthetic (2D synthesis from instance images) training, softmax and relook.
Peer (``--peer``): torchvision's stock Mask R-CNN (``--model maskrcnn``) vs relook, visible AP.
Every row is mean +- std over seeds, scored on the annotated test split with ``pilepick eval``.

Seeds are paired: seed s gives every model the same data order and flips, so the differences
relook - softmax, synthetic - annotated and relook - maskrcnn are taken seed by seed and
reported as mean with a 95 % Student-t interval over the seeds. Every run is scored four ways
from one predictions file: the paper's PQ and the authors' code's PQ (``--variant authors``),
each at the validation-chosen score threshold and at 0.05 (the authors' count of every
detection). A verdict line per table says whether it reproduces the paper's ordering (relook
above softmax by 1.0 mPQ; synthetic 14.2 vs annotated 14.4, i.e. on par): "reproduced" when
the interval lies on the paper's side of 0 (for table 2: contains 0), "reversed" when it lies
on the other side, "inconclusive" otherwise.

Each run is ``pilepick train`` (CPU preset, ``--iters`` iterations, one thread), then
``pilepick eval --save-predictions`` and ``pilepick eval --predictions`` for the four scorings;
runs go ``--jobs`` at a time in subprocesses, and a run whose scores already exist in
``--work`` is not run again (so the script can be stopped and restarted). The datasets are
built first when missing (``pilepick dataset sim`` / ``items``).

    python benchmarks/segment_tables.py --work out/segment_tables --peer     # both tables + peer, 3 seeds
    python benchmarks/segment_tables.py --work out/tables_smoke --iters 4 --seeds 0,1 --scenes 30 --classes 3
    python benchmarks/segment_tables.py --iters 2000 --peer --device cuda --jobs 8   # a GPU machine
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

TABLE1 = [("softmax", "annotated"), ("softmax_x2", "annotated"), ("relook", "annotated")]
TABLE2 = [("softmax", "annotated"), ("softmax", "synthetic"), ("relook", "annotated"), ("relook", "synthetic")]
PEER = [("maskrcnn", "annotated"), ("relook", "annotated")]
KEYS = ("mpq", "msq", "mdq", "map", "ap50", "voc_ap50_amodal", "msq_visible", "msq_occluded")
#: The four scorings of every run: (name, PQ variant, score threshold; None = validation-chosen).
SCORINGS = (("paper", "paper", None), ("paper@0.05", "paper", 0.05),
            ("authors", "authors", None), ("authors@0.05", "authors", 0.05))
#: Two-sided 95 % Student-t quantiles by degrees of freedom (n seeds - 1).
T95 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228}


def pilepick(*args: str, log: Path | None = None) -> None:
    cmd = [sys.executable, "-m", "pilepick.cli", *args]
    if log is None:
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        return
    with open(log, "w") as out:
        subprocess.run(cmd, check=True, stdout=out, stderr=subprocess.STDOUT)


def ensure_data(work: Path, scenes: int, classes: int) -> tuple[Path, Path]:
    from pilepick.assets import load_catalog

    names = ",".join(load_catalog().names[:classes])
    sim, items = work / "data" / "sim", work / "data" / "items"
    if not (sim / "dataset.json").is_file():
        pilepick("dataset", "sim", "--num-scenes", str(scenes), "--out", str(sim), "--classes", names,
                 "--num-objects", str(min(8, classes)), "--no-depth", "--no-progress", "--overwrite")
    if not items.is_dir():
        pilepick("dataset", "items", "--out", str(items), "--classes", names, "--no-progress")
    return sim, items


def run_one(work: Path, sim: Path, items: Path, variant: str, data: str, seed: int, iters: int,
            device: str = "cpu") -> dict:
    name = f"{variant}-{data}-s{seed}"
    run_dir, scores = work / "runs" / name, work / "runs" / name / "test.json"
    if scores.is_file():
        return json.loads(scores.read_text())
    run_dir.mkdir(parents=True, exist_ok=True)
    source = ["--data", str(sim)] if data == "annotated" else ["--synthetic", "--items", str(items),
                                                                "--val", str(sim)]
    t0 = time.perf_counter()
    pilepick("train", "--model", variant, *source, "--out", str(run_dir), "--iters", str(iters),
             "--warmup", str(min(50, iters // 5)), "--seed", str(seed), "--val-every", str(max(iters // 2, 1)),
             "--threads", "1", "--device", device, "--no-progress", "--resume", log=run_dir / "train.log")
    minutes = (time.perf_counter() - t0) / 60
    predictions, stored = run_dir / "test_predictions.json", run_dir / "test_stored.json"
    pilepick("eval", "--weights", str(run_dir / "best.pt"), "--data", str(sim), "--split", "test", "--threads", "1",
             "--save-predictions", str(predictions), "--out", str(stored), "--no-progress", log=run_dir / "eval.log")
    threshold = json.loads(stored.read_text())["score_threshold"]
    result: dict = {"train_minutes": minutes, "score_threshold": threshold}
    for scoring, variant, fixed in SCORINGS:
        out = run_dir / f"test_{scoring}.json"
        pilepick("eval", "--predictions", str(predictions), "--data", str(sim), "--split", "test", "--variant",
                 variant, "--score-threshold", str(threshold if fixed is None else fixed), "--out", str(out),
                 "--no-progress", log=run_dir / f"eval_{scoring}.log")
        result[scoring] = json.loads(out.read_text())
    scores.write_text(json.dumps(result, indent=1))
    paper = result["paper"]
    print(f"{name}: mPQ {paper['mpq']:.3f} (authors {result['authors']['mpq']:.3f}) mAP {paper['map']:.3f} "
          f"({minutes:.1f} min)", flush=True)
    return result


def table(title: str, rows: list[tuple[str, str]], results: dict, seeds: list[int], scoring: str = "paper") -> str:
    """Mean +- std (population std over the seeds) of every key, in percent, for one scoring."""
    head = "| model | training data | " + " | ".join(KEYS) + " | min/run |"
    lines = [f"**{title}**, {scoring} PQ (mean +- std over seeds {seeds}, percent)", "", head,
             "|" + "---|" * (len(KEYS) + 3)]
    for variant, data in rows:
        runs = [results[(variant, data, s)][scoring] for s in seeds]
        cells = [f"{100 * np.mean([r[k] for r in runs]):.1f} +- {100 * np.std([r[k] for r in runs]):.1f}"
                 for k in KEYS]
        minutes = np.mean([results[(variant, data, s)].get("train_minutes", float("nan")) for s in seeds])
        lines.append(f"| {variant} | {data} | " + " | ".join(cells) + f" | {minutes:.1f} |")
    return "\n".join(lines)


def paired_difference(a: list[float], b: list[float]) -> tuple[float, float, float]:
    """Mean of ``a[s] - b[s]`` over paired seeds and its 95 % Student-t interval ``(mean, low, high)``
    (an interval of +-inf with one seed)."""
    d = np.asarray(a, float) - np.asarray(b, float)
    if len(d) < 2:
        return float(d.mean()), float("-inf"), float("inf")
    half = T95.get(len(d) - 1, 1.96) * float(d.std(ddof=1)) / np.sqrt(len(d))
    return float(d.mean()), float(d.mean()) - half, float(d.mean()) + half


def verdict(low: float, high: float, expect: str) -> str:
    """``expect`` "positive": reproduced when the interval is above 0; "on par": when it holds 0
    (one seed has no interval: inconclusive)."""
    if not (np.isfinite(low) and np.isfinite(high)):
        return "inconclusive (one seed: no interval)"
    if expect == "on par":
        return "reproduced (on par)" if low <= 0.0 <= high else ("differs: higher" if low > 0 else "differs: lower")
    return "reproduced" if low > 0.0 else ("reversed" if high < 0.0 else "inconclusive")


def differences(pairs: list[tuple[str, tuple[str, str], tuple[str, str], str]], results: dict, seeds: list[int],
                keys: tuple[str, ...] = ("mpq",)) -> list[str]:
    """Lines ``a - b: key mean [low, high] pp`` per scoring, and a verdict line per pair (paper PQ)."""
    lines = []
    for label, a, b, expect in pairs:
        for key in keys:
            cells = []
            for scoring, _, _ in SCORINGS:
                mean, low, high = paired_difference([results[(*a, s)][scoring][key] for s in seeds],
                                                    [results[(*b, s)][scoring][key] for s in seeds])
                cells.append(f"{scoring} {100 * mean:+.1f} [{100 * low:+.1f}, {100 * high:+.1f}]")
            mean, low, high = paired_difference([results[(*a, s)]["paper"][key] for s in seeds],
                                                [results[(*b, s)]["paper"][key] for s in seeds])
            lines.append(f"- {label}, {key} (paired over seeds {seeds}, pp, 95 % interval): " + "; ".join(cells))
            if key == keys[0]:
                lines.append(f"  - verdict ({key}, paper PQ): {verdict(low, high, expect)}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("out/segment_tables"), help="data, runs and scores")
    parser.add_argument("--iters", type=int, default=250, help="iterations per run (default 250)")
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated seeds (default 0,1,2)")
    parser.add_argument("--scenes", type=int, default=600, help="sim piles (80/10/10 split; default 600)")
    parser.add_argument("--classes", type=int, default=10,
                        help="use the first N catalog classes (default 10; 40 = the whole catalog)")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time, one thread each (default 2)")
    parser.add_argument("--peer", action="store_true", help="also train the stock Mask R-CNN peer (maskrcnn)")
    parser.add_argument("--device", default="cpu",
                        help="torch device of the training runs (default cpu; cuda: --jobs runs share the GPU); "
                             "evaluation stays on the CPU")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    sim, items = ensure_data(args.work, args.scenes, args.classes)
    rows = TABLE1 + TABLE2 + (PEER if args.peer else [])
    wanted = sorted({(v, d, s) for v, d in rows for s in seeds}, key=lambda r: (r[2], r[1], r[0]))
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = {key: pool.submit(run_one, args.work, sim, items, *key, args.iters, args.device)
                   for key in wanted}
        results = {key: f.result() for key, f in futures.items()}
    ann, syn = "annotated", "synthetic"
    parts = []
    for scoring, _, _ in SCORINGS:
        parts.append(table("Table 1: mask loss and relook, trained on annotated sim piles", TABLE1, results, seeds,
                           scoring))
    parts.append("\n".join(differences([("relook - softmax", ("relook", ann), ("softmax", ann), "positive"),
                                        ("relook - softmax_x2", ("relook", ann), ("softmax_x2", ann), "positive")],
                                       results, seeds)))
    for scoring, _, _ in SCORINGS:
        parts.append(table("Table 2: annotated vs synthetic training data", TABLE2, results, seeds, scoring))
    parts.append("\n".join(differences([("softmax: synthetic - annotated", ("softmax", syn), ("softmax", ann), "on par"),
                                        ("relook: synthetic - annotated", ("relook", syn), ("relook", ann), "on par")],
                                       results, seeds)))
    if args.peer:
        parts.append(table("Peer: torchvision's stock Mask R-CNN vs relook", PEER, results, seeds))
        parts.append("\n".join(differences([("relook - maskrcnn", ("relook", ann), ("maskrcnn", ann), "positive")],
                                           results, seeds, keys=("map", "ap50"))))
    text = "\n\n".join(parts)
    (args.work / "tables.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
