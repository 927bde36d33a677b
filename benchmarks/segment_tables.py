"""Reproduce the paper's two segmentation tables on our data, with a small CPU configuration.

The smaller configuration: the CPU preset (ResNet-18 C4 at half width, 320x240), ``--iters``
iterations at batch 2 on one thread, and the first ``--classes`` catalog classes (10 by default),
so that a from-scratch run learns something in about 10 minutes.

Table 1: softmax vs softmax_x2 vs relook, trained on the annotated (sim) train split.
Table 2: annotated vs synthetic (2D synthesis from instance images) training, softmax and relook.
Every row is mean +- std over seeds, scored on the annotated test split with ``pilepick eval``.

Each run is ``pilepick train`` (CPU preset, ``--iters`` iterations, one thread) followed by
``pilepick eval --json``; runs go ``--jobs`` at a time in subprocesses, and a run whose scores
already exist in ``--work`` is not run again (so the script can be stopped and restarted).
The datasets are built first when missing (``pilepick dataset sim`` / ``items``).

    python benchmarks/segment_tables.py --work out/segment_tables            # both tables, 3 seeds
    python benchmarks/segment_tables.py --work out/segment_tables --iters 250 --seeds 0,1,2 --classes 10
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
KEYS = ("mpq", "msq", "mdq", "map", "msq_visible", "msq_occluded")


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


def run_one(work: Path, sim: Path, items: Path, variant: str, data: str, seed: int, iters: int) -> dict:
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
             "--threads", "1", "--no-progress", "--resume", log=run_dir / "train.log")
    minutes = (time.perf_counter() - t0) / 60
    pilepick("eval", "--weights", str(run_dir / "best.pt"), "--data", str(sim), "--split", "test", "--threads", "1",
             "--out", str(scores), "--no-progress", log=run_dir / "eval.log")
    result = json.loads(scores.read_text())
    result["train_minutes"] = minutes
    scores.write_text(json.dumps(result, indent=1))
    print(f"{name}: mPQ {result['mpq']:.3f} mAP {result['map']:.3f} ({minutes:.1f} min)", flush=True)
    return result


def table(title: str, rows: list[tuple[str, str]], results: dict, seeds: list[int]) -> str:
    head = "| model | training data | " + " | ".join(KEYS) + " | min/run |"
    lines = [f"**{title}** (mean +- std over seeds {seeds}, percent)", "", head,
             "|" + "---|" * (len(KEYS) + 3)]
    for variant, data in rows:
        runs = [results[(variant, data, s)] for s in seeds]
        cells = [f"{100 * np.mean([r[k] for r in runs]):.1f} +- {100 * np.std([r[k] for r in runs]):.1f}"
                 for k in KEYS]
        minutes = np.mean([r.get("train_minutes", float("nan")) for r in runs])
        lines.append(f"| {variant} | {data} | " + " | ".join(cells) + f" | {minutes:.1f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("out/segment_tables"), help="data, runs and scores")
    parser.add_argument("--iters", type=int, default=250, help="iterations per run (default 250)")
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated seeds (default 0,1,2)")
    parser.add_argument("--scenes", type=int, default=600, help="sim piles (80/10/10 split; default 600)")
    parser.add_argument("--classes", type=int, default=10,
                        help="use the first N catalog classes (default 10; 40 = the whole catalog)")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time, one thread each (default 2)")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    sim, items = ensure_data(args.work, args.scenes, args.classes)
    wanted = sorted({(v, d, s) for v, d in TABLE1 + TABLE2 for s in seeds}, key=lambda r: (r[2], r[1], r[0]))
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = {key: pool.submit(run_one, args.work, sim, items, *key, args.iters) for key in wanted}
        results = {key: f.result() for key, f in futures.items()}
    text = "\n\n".join([table("Table 1: mask loss and relook, trained on annotated sim piles", TABLE1, results, seeds),
                        table("Table 2: annotated vs synthetic training data", TABLE2, results, seeds)])
    (args.work / "tables.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
