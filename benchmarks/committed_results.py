"""Results files committed as they land, for the benchmark scripts that run for hours
(``segment_tables.py``, ``picking_table.py``): a new machine then loses only the unit in flight."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def commit_file(path: Path, message: str) -> None:
    """``git add`` and commit ``path`` alone (retried while another git command holds the index);
    a line on stderr when it cannot be done."""
    for _ in range(10):
        added = subprocess.run(["git", "-C", str(ROOT), "add", str(path)], capture_output=True)
        done = subprocess.run(["git", "-C", str(ROOT), "commit", "-q", "-m", message, "--", str(path)],
                              capture_output=True)
        if added.returncode == 0 and done.returncode == 0:
            return
        time.sleep(3)
    print(f"could not commit {path}: {done.stderr.decode().strip()}", file=sys.stderr)
