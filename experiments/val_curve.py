"""Validation mPQ against iteration for a chain of training runs (the model card's plot).

    python experiments/val_curve.py assets/weights/training_runs.json --out assets/weights/val_mpq.png

The JSON file lists the runs in order, each ``{"name": ..., "command": ..., "val": [[iter, mpq], ...]}``
(iterations of that run) or ``{"name": ..., "history": "OUT/history.json"}`` (read from the run's
``history.json``); a run starts where the previous one ended. Prints one table row per validation and
writes the plot atomically.
"""

from __future__ import annotations

import argparse
import io
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from pilepick.core.io import atomic_write_bytes  # noqa: E402


def run_points(run: dict) -> list[tuple[int, float]]:
    """``[(iteration within the run, validation mPQ), ...]`` of one run entry."""
    if "history" in run:
        history = json.loads(Path(run["history"]).read_text(encoding="utf-8"))
        return [(int(e["iter"]), float(e["val"]["mpq"])) for e in history if "val" in e]
    return [(int(i), float(m)) for i, m in run["val"]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, help="JSON list of runs (see the module docstring)")
    parser.add_argument("--out", type=Path, required=True, help="PNG to write")
    args = parser.parse_args()
    runs = json.loads(args.runs.read_text(encoding="utf-8"))
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=100)
    start, joint = 0, []  # a run's line starts at the previous run's last point
    print("| run | iteration (all runs) | validation mPQ |\n|---|---|---|")
    for run in runs:
        points = [(start + i, m) for i, m in run_points(run)]
        for x, y in points:
            print(f"| {run['name']} | {x} | {y:.3f} |")
        xs, ys = zip(*(joint + points))
        ax.plot(xs, ys, marker="o", label=run["name"])
        start, joint = points[-1][0], points[-1:]
    ax.set_xlabel("training iteration (batch 2), all runs")
    ax.set_ylabel("validation mPQ (100 images)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    atomic_write_bytes(args.out, buffer.getvalue())
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
