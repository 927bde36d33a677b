"""Results files committed as they land, for the benchmark scripts that run for hours
(``segment_tables.py``, ``picking_table.py``): a new machine then loses only the unit in flight.

Each script also keeps a block of the README, between the lines ``<!-- NAME: begin -->`` and
``<!-- NAME: end -->``, equal to its brief report of the committed results: it rewrites the block
and commits it with each results file, so the README never lags the results it shows."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def plural(n: int, noun: str) -> str:
    """``1 run``, ``2 runs``."""
    return f"{n} {noun}" + ("" if n == 1 else "s")


def commit_files(paths: list[Path], message: str) -> None:
    """``git add`` and commit ``paths`` alone (retried while another git command holds the index);
    a line on stderr when it cannot be done."""
    names = [str(p) for p in paths]
    for _ in range(10):
        added = subprocess.run(["git", "-C", str(ROOT), "add", *names], capture_output=True)
        done = subprocess.run(["git", "-C", str(ROOT), "commit", "-q", "-m", message, "--", *names],
                              capture_output=True)
        if added.returncode == 0 and done.returncode == 0:
            return
        time.sleep(3)
    print(f"could not commit {', '.join(names)}: {done.stderr.decode().strip()}", file=sys.stderr)


def _markers(name: str) -> tuple[str, str]:
    return f"<!-- {name}: begin -->\n", f"<!-- {name}: end -->\n"


def readme_block(name: str, readme: Path = README) -> str:
    """The README's text between the ``name`` markers (without them). SystemExit naming the
    file when a marker is missing."""
    text = readme.read_text()
    begin, end = _markers(name)
    start, stop = text.find(begin), text.find(end)
    if start < 0 or stop < start:
        raise SystemExit(f"{readme} has no block '{begin.strip()}' ... '{end.strip()}'")
    return text[start + len(begin):stop]


def write_readme_block(name: str, body: str, readme: Path = README) -> bool:
    """Replace the README's ``name`` block with ``body`` (a trailing newline added), atomically;
    True when the text changed."""
    from pilepick.core.io import atomic_write_bytes

    body = body.rstrip("\n") + "\n"
    old = readme_block(name, readme)
    if old == body:
        return False
    begin, _ = _markers(name)
    text = readme.read_text()
    start = text.find(begin) + len(begin)
    atomic_write_bytes(readme, (text[:start] + body + text[start + len(old):]).encode())
    return True
