"""``pilepick bench`` on the command line: each policy once, the episode count bounded."""

from __future__ import annotations

from pathlib import Path

import pytest

from pilepick.cli import main


@pytest.mark.parametrize("argv, message", [
    (["--policies", "greedy,greedy"], "--policies ['greedy', 'greedy'] hold 'greedy' twice"),
    (["--policies", "occlusion:surface=top,greedy,occlusion:surface=top"], "hold 'occlusion:surface=top' twice"),
    (["--policies", "greedy,greedy:"], "hold one policy twice ('greedy' and 'greedy:')"),
    (["--episodes", "30000"], "--episodes 30000 x 4 policies = 120000 episodes must be at most 100,000"),
    (["--episodes", "1000000000000"], "--episodes 1000000000000 must be at most 100,000"),
])
def test_repeated_policies_and_too_many_episodes_exit_2_before_any_episode(tmp_path: Path, capsys, argv, message):
    out = tmp_path / "bench"
    assert main(["bench", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()
