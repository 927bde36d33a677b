"""``pilepick bench`` with a user's policy (``module:Class`` from a folder on PYTHONPATH) and a user's
perception (by the name an installed distribution's entry point gives it), in a fresh process."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from pilepick.cli import main

USER_CODE = '''
from pathlib import Path

from pilepick.perception.oracle import OraclePerception
from pilepick.policies.baselines import GreedyPolicy


class MyPolicy(GreedyPolicy):
    name = "mine"


class MyPerception(OraclePerception):
    name = "myperc"

    def __init__(self, tag="none"):
        self.tag = tag

    def perceive(self, observation, info):
        Path(__file__).with_name("perceived.txt").write_text(str(self.tag))
        return super().perceive(observation, info)


class NotAPolicy:
    pass
'''


@pytest.fixture()
def user_dir(tmp_path: Path) -> Path:
    """A folder holding the module ``tmpmod`` and a distribution whose entry point names MyPerception."""
    folder = tmp_path / "user"
    folder.mkdir()
    (folder / "tmpmod.py").write_text(textwrap.dedent(USER_CODE))
    dist = folder / "tmpmod_plugins-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: tmpmod-plugins\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[pilepick.perceptions]\nmyperc = tmpmod:MyPerception\n")
    return folder


def test_bench_runs_a_users_policy_and_an_installed_perception(user_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "bench"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(user_dir), os.environ.get("PYTHONPATH")]))}
    proc = subprocess.run([sys.executable, "-m", "pilepick.cli", "bench", "--policies", "greedy,tmpmod:MyPolicy",
                           "--perception", "myperc:tag=seen", "--episodes", "1", "--no-gifs", "--robot", "floating",
                           "--difficulty", "any", "--num-objects", "3", "--width", "160", "--height", "120",
                           "--workers", "1", "--out", str(out)],
                          env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = json.loads((out / "results.json").read_text())
    assert results["config"]["perception"] == "myperc:tag=seen"
    assert [row["policy"] for row in results["episodes"]] == ["greedy", "tmpmod:MyPolicy"]
    assert (user_dir / "perceived.txt").read_text() == "seen"


def test_a_class_that_is_no_policy_exits_2_in_one_line(user_dir: Path, monkeypatch, capsys) -> None:
    monkeypatch.syspath_prepend(str(user_dir))
    monkeypatch.delitem(sys.modules, "tmpmod", raising=False)
    assert main(["bench", "--policies", "tmpmod:NotAPolicy", "--no-gifs"]) == 2
    err = capsys.readouterr().err
    assert "policy 'tmpmod:NotAPolicy' is <class 'tmpmod.NotAPolicy'>, not a subclass of pilepick.policies.base" \
           ".Policy" in err and len(err.strip().splitlines()) == 1, err
    assert main(["bench", "--perception", "tmpmod:NotAPolicy", "--no-gifs"]) == 2
    assert "not a subclass of pilepick.perception.base.Perception" in capsys.readouterr().err
    assert main(["bench", "--policies", "nosuchmodule:Policy", "--no-gifs"]) == 2
    assert "cannot import module 'nosuchmodule'" in capsys.readouterr().err
