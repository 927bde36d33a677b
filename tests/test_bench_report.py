"""pilepick.bench.report: results.json records the machine its figures came from, results.md names it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pilepick.bench.report import machine_line
from pilepick.cli import main
from pilepick.core.provenance import VECTOR_FLAGS, cpu_model


def test_the_machine_line_names_cpu_flags_libraries_and_commit():
    record = {"cpu": "AMD EPYC 7B13", "cpu_flags": ["avx2", "fma"], "cores": 2,
              "versions": {"mujoco": "4.0.1", "torch": "2.9.0", "numpy": "2.3.0", "mink": "1.0"},
              "commit": "0123456789abcdef-dirty"}
    assert machine_line(record) == ("AMD EPYC 7B13 (avx2, fma), 2 cores; mujoco 4.0.1, torch 2.9.0, numpy 2.3.0; "
                                    "commit 01234567 with local changes")
    assert machine_line({**record, "cpu_flags": [], "commit": None}).endswith("no git checkout")
    assert "(none of the vector extensions recorded)" in machine_line({**record, "cpu_flags": []})


def test_a_tiny_bench_records_its_provenance(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    out = tmp_path / "bench"
    assert main(["bench", "--episodes", "1", "--policies", "greedy", "--robot", "floating", "--no-gifs",
                 "--num-objects", "3", "--workers", "1", "--out", str(out)]) == 0
    capsys.readouterr()
    results = json.loads((out / "results.json").read_text())
    record = results["provenance"]
    assert record["cpu"] == cpu_model() and set(record["cpu_flags"]) <= set(VECTOR_FLAGS)
    import mujoco
    import numpy
    import torch

    assert record["versions"]["mujoco"] == mujoco.__version__
    assert record["versions"]["numpy"] == numpy.__version__
    assert record["versions"]["torch"].split("+")[0] == torch.__version__.split("+")[0]
    assert record["commit"] is None or len(record["commit"].removesuffix("-dirty")) == 40
    assert list(results)[:2] == ["config", "provenance"] and "order_breaks" not in results
    text = (out / "results.md").read_text()
    assert f"Machine: {machine_line(record)}" in text and "Where the order breaks" not in text
