"""benchmarks/step_against.py times both checkouts' steps on the same images and names a bad folder."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "benchmarks" / "step_against.py"), *args],
                          capture_output=True, text=True, timeout=600, cwd=ROOT / "benchmarks")


def test_step_against_this_checkout_prints_both_rows_and_the_ratio():
    proc = _run(str(ROOT), "--rounds", "1", "--steps", "1", "--threads", "1", "--precision", "fp32")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = [line for line in proc.stdout.splitlines() if line.startswith(("| before", "| now"))]
    assert len(rows) == 2 and all("| fp32 |" in row for row in rows), proc.stdout
    assert "speed-up: " in proc.stdout and "x (median)" in proc.stdout


def test_step_against_a_folder_without_pilepick_names_it(tmp_path: Path):
    proc = _run(str(tmp_path), "--rounds", "1")
    assert proc.returncode != 0
    assert str(tmp_path) in proc.stderr and "no pilepick/" in proc.stderr
