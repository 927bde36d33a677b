"""benchmarks/fuzz.py and benchmarks/soak.py run and report no bug on a short run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def _run(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(BENCHMARKS / script), *args], capture_output=True, text=True,
                          timeout=300, cwd=BENCHMARKS)


def test_fuzz_counts_every_outcome_and_finds_no_bug():
    proc = _run("fuzz.py", "--episodes", "1", "--invalid-per-step", "20", "--num-objects", "2")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "| after the end | 1 | EpisodeEndedError 1 |" in proc.stdout
    assert "state corrupted in 0 episode(s); bugs: 0" in proc.stdout


def test_soak_samples_memory_and_counts_exceptions():
    proc = _run("soak.py", "--episodes", "10", "--num-objects", "2", "--privileged", "no")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "10 episodes" in proc.stdout and "RSS (MB) by episode: 0: " in proc.stdout and ", 10: " in proc.stdout
    assert "exceptions: 0" in proc.stdout
