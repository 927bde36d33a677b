"""``benchmarks/segment_tables.py --report``: the tables and verdicts rebuilt from results files alone."""

from __future__ import annotations

import argparse
import importlib
import json
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "segment_tables.py"
KEYS = ("mpq", "msq", "mdq", "map", "voc_ap50_amodal", "msq_visible", "msq_occluded")


def _result(variant: str, data: str, seed: int, mpq: float) -> dict:
    scores = {k: mpq for k in KEYS}
    return {"run": f"{variant}-{data}-s{seed}", "variant": variant, "data": data, "seed": seed, "iters": 1500,
            "train_minutes": 60.0, "trunk": "ab" * 32,
            "provenance": {"cpu": "Test CPU", "cpu_flags": ["avx2"]},
            **{s: scores for s in ("paper", "paper@0.05", "authors", "authors@0.05")}}


def _script(name: str) -> ModuleType:
    """A module of benchmarks/, imported as the scripts import each other (by plain name, from beside them)."""
    sys.path.insert(0, str(SCRIPT.parent))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(SCRIPT.parent))


def _report(results: Path) -> str:
    done = subprocess.run([sys.executable, str(SCRIPT), "--report", "--results", str(results)], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_the_report_pairs_seeds_and_gives_the_verdicts(tmp_path: Path) -> None:
    assert _report(tmp_path) == "no finished run yet\n"
    (tmp_path / "softmax-annotated-s0.json").write_text(json.dumps(_result("softmax", "annotated", 0, 0.3)))
    assert _report(tmp_path).startswith("1 run, 1.0 h of training in all")
    gaps = {0: 0.010, 1: 0.012, 2: 0.014}  # relook - softmax, seed by seed: +1.2 [+0.7, +1.7] points
    for seed, gap in gaps.items():
        for variant, mpq in (("softmax", 0.30), ("softmax_x2", 0.31 + gap), ("relook", 0.30 + gap)):
            (tmp_path / f"{variant}-annotated-s{seed}.json").write_text(json.dumps(_result(variant, "annotated",
                                                                                           seed, mpq + seed / 100)))
    text = _report(tmp_path)
    assert "9 runs, 9.0 h of training in all" in text and "Test CPU (avx2): 9 runs" in text
    assert "| relook | annotated | 32.2 +- 1.0 |" in text  # 30 + gap + seed: 31.0, 32.2, 33.4
    assert "relook - softmax, mpq (paired over seeds [0, 1, 2], points, 95 % interval): paper +1.2 [+0.7, +1.7]" in text
    assert "verdict: paper PQ: reproduced; authors PQ: reproduced" in text
    assert "relook - softmax_x2" in text and "paper -1.0 [-1.0, -1.0]" in text
    assert "(no seed has finished every row yet)" in text  # table 2 has no synthetic run


def test_table_1_runs_at_every_seed_before_table_2_and_the_peer() -> None:
    segment_tables = _script("segment_tables")
    names = [run.name for run in segment_tables.wanted_runs([0, 1, 2], peer=True)]
    assert len(names) == len(set(names)) == 18
    table1 = [n for n in names if n.split("-")[0] != "maskrcnn" and "-annotated-" in n]
    assert names[:9] == table1  # the picking table needs Table 1's median seeds first
    assert names[9:15] == [f"{v}-synthetic-s{s}" for s in (0, 1, 2) for v in ("relook", "softmax")]
    assert names[15:] == [f"maskrcnn-annotated-s{s}" for s in (0, 1, 2)]
    assert segment_tables.wanted_runs([0], peer=False) == \
        [segment_tables.Run(v, d, 0) for v, d in [("relook", "annotated"), ("softmax", "annotated"),
                                                  ("softmax_x2", "annotated"), ("relook", "synthetic"),
                                                  ("softmax", "synthetic")]]


def test_the_readme_block_is_the_brief_report_of_the_committed_results() -> None:
    committed_results, segment_tables = _script("committed_results"), _script("segment_tables")
    results = segment_tables.load_results(segment_tables.RESULTS)
    block = committed_results.readme_block(segment_tables.README_BLOCK)
    assert block == segment_tables.brief(results) + "\n", "run: python benchmarks/segment_tables.py --readme"
    rows = {(run.variant, run.data) for run in results}
    for variant, data in rows:  # each row: the mean test mPQ over its seeds, and those seeds
        seeds = sorted(r.seed for r in results if (r.variant, r.data) == (variant, data))
        mpq = float(np.mean([results[segment_tables.Run(variant, data, s)]["paper"]["mpq"] for s in seeds]))
        line = next(line for line in block.splitlines() if line.startswith(f"| {variant} | {data} | "))
        assert line.startswith(f"| {variant} | {data} | {100 * mpq:.1f}") and f"| {','.join(map(str, seeds))} |" in line


def test_the_brief_report_gives_each_row_its_seeds_and_each_claim_its_verdict(tmp_path: Path) -> None:
    segment_tables = _script("segment_tables")
    for seed, gap in {0: 0.010, 1: 0.012, 2: 0.014}.items():
        for variant, mpq in (("softmax", 0.30), ("relook", 0.30 + gap)):
            (tmp_path / f"{variant}-annotated-s{seed}.json").write_text(json.dumps(_result(variant, "annotated",
                                                                                           seed, mpq)))
    (tmp_path / "relook-synthetic-s0.json").write_text(json.dumps(_result("relook", "synthetic", 0, 0.25)))
    text = segment_tables.brief(segment_tables.load_results(tmp_path))
    assert "| softmax | annotated | 30.0 +- 0.0 | 30.0 +- 0.0 | 30.0 +- 0.0 | 13.4 | 0,1,2 | 1500 | 60 |" in text
    assert "| relook | synthetic | 25.0 | 25.0 | 25.0 | 14.2 | 0 | 1500 | 60 |" in text  # one seed: no std
    assert "| softmax_x2 | annotated | (not run yet) |" in text
    assert "paper +1.2 [+0.7, +1.7]" in text and "verdict: paper PQ: reproduced; authors PQ: reproduced" in text
    assert "paper@0.05" not in text  # the brief keeps the validation-chosen thresholds only
    assert "relook: synthetic - annotated, mpq (paired over seeds [0]" in text and "inconclusive (one seed" in text
    assert segment_tables.brief({}) == "(no run has finished yet)"


def test_the_peer_runs_relooks_wall_time_from_probes_of_training_steps_alone(tmp_path: Path, monkeypatch) -> None:
    segment_tables = _script("segment_tables")
    calls = []
    monkeypatch.setattr(segment_tables, "pilepick", lambda *argv, log: calls.append(argv))
    # the probes' training seconds over PROBE steps: relook 3 s a step, the peer 2 s
    minutes = {"relook": 3 * segment_tables.PROBE / 60, "maskrcnn": 2 * segment_tables.PROBE / 60}
    monkeypatch.setattr(segment_tables, "train_minutes", lambda run_dir: minutes[run_dir.name.split("-")[0]])
    args = argparse.Namespace(work=tmp_path / "work", results=tmp_path / "results", trunk=Path("trunk.pt"),
                              iters=1500, threads=1, device="cpu", commit=False)
    args.results.mkdir()
    assert segment_tables.peer_iters(args, Path("sim"), Path("items")) == 2250
    assert [c[2] for c in calls] == ["relook", "maskrcnn"]
    for argv in calls:  # one validation of one image, one checkpoint: the probe times training steps
        flags = dict(zip(argv[3::2], argv[4::2]))
        assert flags["--val-images"] == "1" and flags["--val-every"] == flags["--checkpoint-every"] == \
            str(segment_tables.PROBE)
    timing = json.loads((args.results / "peer_timing.json").read_text())
    assert timing["seconds_per_iter"] == {"relook": 3.0, "maskrcnn": 2.0}
    calls.clear()
    assert segment_tables.peer_iters(args, Path("sim"), Path("items")) == 2250 and calls == []  # kept, not re-timed
    segment_tables.train_run(segment_tables.Run("relook", "annotated", 0), args, Path("sim"), Path("items"), 1500)
    flags = dict(zip(calls[0][3::2], calls[0][4::2]))
    assert "--val-images" not in flags and flags["--val-every"] == "500" and flags["--checkpoint-every"] == "100"


def test_the_peer_is_compared_on_both_pqs_and_on_map(tmp_path: Path) -> None:
    segment_tables = _script("segment_tables")
    for seed, gap in {0: 0.010, 1: 0.012, 2: 0.014}.items():  # relook - maskrcnn: +1.2 [+0.7, +1.7] points
        for variant, mpq in (("maskrcnn", 0.30), ("relook", 0.30 + gap)):
            (tmp_path / f"{variant}-annotated-s{seed}.json").write_text(json.dumps(_result(variant, "annotated",
                                                                                           seed, mpq)))
    results = segment_tables.load_results(tmp_path)
    for text in (segment_tables.brief(results), segment_tables.report(results)):
        assert "relook - maskrcnn, mpq (paired over seeds [0, 1, 2], points, 95 % interval): paper +1.2 [+0.7, +1.7]" \
            in text
        assert "verdict: paper PQ: reproduced; authors PQ: reproduced" in text
        assert "relook - maskrcnn, map (paired over seeds [0, 1, 2]" in text
        assert "verdict: map: reproduced" in text  # mAP is one number, not a PQ variant
    assert segment_tables.PEER_NOTE in segment_tables.brief(results)
    assert "Peer: torchvision's stock Mask R-CNN vs relook, equal training wall time**, authors" in \
        segment_tables.report(results)
