"""``benchmarks/committed_results.py``: the README blocks the long benchmark scripts keep."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture()
def committed_results():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import committed_results
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    return committed_results


def test_a_block_is_replaced_and_nothing_else_changes(tmp_path: Path, committed_results) -> None:
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- t: begin -->\nold\nrows\n<!-- t: end -->\noutro\n")
    assert committed_results.readme_block("t", readme) == "old\nrows\n"
    assert committed_results.write_readme_block("t", "new", readme) is True
    assert readme.read_text() == "intro\n<!-- t: begin -->\nnew\n<!-- t: end -->\noutro\n"
    assert committed_results.write_readme_block("t", "new\n", readme) is False  # unchanged: nothing to commit
    assert sorted(p.name for p in tmp_path.iterdir()) == ["README.md"]  # no temporary file left


def test_a_missing_marker_is_one_line_naming_the_file(tmp_path: Path, committed_results) -> None:
    readme = tmp_path / "README.md"
    readme.write_text("<!-- t: end -->\n<!-- t: begin -->\n")
    with pytest.raises(SystemExit, match="README.md has no block '<!-- t: begin -->'"):
        committed_results.write_readme_block("t", "x", readme)
    assert readme.read_text() == "<!-- t: end -->\n<!-- t: begin -->\n"
