"""``pilepick compare``: two results files (or their folders) paired by seed; bad input is one line and exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pilepick.cli import main


def _results(path: Path, policy: str, outcomes: list[tuple[bool, bool, int]], provenance: dict | None = None) -> Path:
    """Write a bench-like results.json: one episode per (success, order_correct, picks), seeds 0, 1, ..."""
    episodes = [{"policy": policy, "seed": k, "scores": {"success": s, "order_correct": o, "num_picks": n,
                                                         "unnecessary_picks": 0, "premature_target_picks": 0,
                                                         "failed_picks": 0}}
                for k, (s, o, n) in enumerate(outcomes)]
    data = {"config": {}, "episodes": episodes, **({"provenance": provenance} if provenance else {})}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))
    return path


def test_compare_prints_both_tables_for_files_or_folders(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    a = _results(tmp_path / "a" / "results.json", "occlusion", [(True, False, 3)] * 5)
    b = _results(tmp_path / "b" / "results.json", "occlusion", [(True, True, 2)] * 5)
    assert main(["compare", str(a), str(b)]) == 0
    out = capsys.readouterr().out
    assert "5 paired episodes" in out and "| order_correct | 0% | 100% | 0 | 5 | 0.06 |" in out
    assert "| num_picks | 3.00 | 2.00 | -1.00 [-1.00, -1.00] |" in out and "note:" not in out
    assert main(["compare", str(a.parent), str(b.parent)]) == 0  # the --out folders
    assert "5 paired episodes" in capsys.readouterr().out


def test_compare_two_policies_of_one_run_and_notes_other_machines(tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]):
    run = _results(tmp_path / "run.json", "greedy", [(True, False, 1)] * 3)
    data = json.loads(run.read_text())
    data["episodes"] += [{**e, "policy": "occlusion", "scores": {**e["scores"], "order_correct": True}}
                         for e in data["episodes"]]
    run.write_text(json.dumps(data))
    assert main(["compare", str(run), str(run), "--policy-a", "greedy", "--policy-b", "occlusion"]) == 0
    assert "| order_correct | 0% | 100% | 0 | 3 |" in capsys.readouterr().out
    machine = {"cpu": "AMD EPYC", "cpu_flags": ["avx2"], "versions": {"mujoco": "4.0.1"}}
    a = _results(tmp_path / "a.json", "greedy", [(True, True, 1)], machine)
    b = _results(tmp_path / "b.json", "greedy", [(True, True, 1)], {**machine, "cpu": "Intel Xeon"})
    assert main(["compare", str(a), str(b)]) == 0
    assert "note: the runs come from different machines" in capsys.readouterr().out


@pytest.mark.parametrize("case, words", [
    ("missing", "not found"),
    ("corrupt", "not valid JSON"),
    ("two policies", "name the one to compare"),
    ("no shared seed", "share no episode seed"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str, words: str):
    a = _results(tmp_path / "a.json", "greedy", [(True, True, 1)] * 2)
    b = tmp_path / "b.json"
    if case == "corrupt":
        b.write_text("{not json")
    elif case == "two policies":
        data = json.loads(a.read_text())
        data["episodes"] += [{**e, "policy": "occlusion"} for e in data["episodes"]]
        b.write_text(json.dumps(data))
    elif case == "no shared seed":
        data = json.loads(a.read_text())
        b.write_text(json.dumps({**data, "episodes": [{**e, "seed": e["seed"] + 10} for e in data["episodes"]]}))
    assert main(["compare", str(a), str(b)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pilepick compare: error:") and words in err and len(err.splitlines()) == 1
