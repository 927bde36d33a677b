"""Tests for pilepick.core.provenance: what a results file records about the machine."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np

from pilepick.core import provenance as prov


def test_provenance_names_the_cpu_its_vector_flags_and_the_versions() -> None:
    record = json.loads(json.dumps(prov.provenance()))  # JSON-ready
    assert record["cpu"] and set(record["cpu_flags"]) <= set(prov.VECTOR_FLAGS)
    assert record["versions"]["numpy"] == np.__version__
    flags = Path("/proc/cpuinfo").read_text().split("flags", 1)[1].split("\n", 1)[0].split()
    assert ("avx2" in record["cpu_flags"]) == ("avx2" in flags)
    assert ("amx_bf16" in record["cpu_flags"]) == ("amx_bf16" in flags)


def test_git_commit_of_a_checkout_and_outside_one(tmp_path: Path) -> None:
    assert prov.git_commit(tmp_path) is None
    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    (tmp_path / "a.txt").write_text("1")
    for args in (["add", "a.txt"], ["-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "a"]):
        subprocess.run(["git", "-C", str(tmp_path), *args], check=True)
    head = prov.git_commit(tmp_path)
    assert head is not None and len(head) == 40
    (tmp_path / "a.txt").write_text("2")
    assert prov.git_commit(tmp_path) == f"{head}-dirty"
