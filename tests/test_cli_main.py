"""The CLI's central handling of bad input: a message and exit code 2, never a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from pilepick import cli
from pilepick.cli import main


def _error(capsys: pytest.CaptureFixture) -> str:
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    return captured.err


@pytest.mark.parametrize("argv,message", [
    (["bench", "--seed", "-1"], "--seed -1 must be >= 0"),
    (["bench", "--workers", "0"], "--workers 0 must be >= 1"),
    (["bench", "--workers", "-2"], "--workers -2 must be >= 1"),
    (["bench", "--episodes", "0"], "--episodes 0 must be >= 1"),
    (["eval", "--threads", "-1", "--weights", "w.pt", "--data", "d"], "--threads -1 must be >= 1"),
    (["pile", "--width", "0", "--out", "x"], "--width 0 must be >= 1"),
    (["pile", "--height", "0", "--out", "x"], "--height 0 must be >= 1"),
    (["dataset", "sim", "--num-scenes", "2", "--width", "0", "--out", "x"], "--width 0 must be >= 1"),
])
def test_out_of_range_options_exit_2_with_the_value(capsys, argv, message):
    assert main(argv) == 2
    assert message in _error(capsys)


def test_out_at_an_existing_file_or_under_a_file_exits_2(tmp_path: Path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert main(["pile", "--num-objects", "3", "--out", str(afile)]) == 2
    assert f"pilepick pile: error: File exists: {afile}" in _error(capsys)
    assert main(["pile", "--num-objects", "3", "--out", str(afile / "sub")]) == 2
    assert f"Not a directory: {afile / 'sub'}" in _error(capsys)


def test_os_errors_of_any_command_exit_2(monkeypatch, capsys):
    # A read-only folder cannot be made here (tests may run as root): raise what writing into one raises.
    def read_only(args):
        raise PermissionError(13, "Permission denied", "/ro/out/results.json")

    monkeypatch.setattr(cli.bench, "run", read_only)
    assert main(["bench", "--out", "/ro/out"]) == 2
    assert "pilepick bench: error: Permission denied: /ro/out/results.json" in _error(capsys)


def test_check_ranges_accepts_the_defaults():
    for argv in (["bench"], ["pile", "--out", "x"], ["dataset", "sim", "--num-scenes", "1", "--out", "x"]):
        assert cli.check_ranges(cli.build_parser().parse_args(argv)) is None


def test_bench_find_target_flag_defaults_to_the_perceptions_choice():
    from pilepick.cli import build_parser

    parse = build_parser().parse_args
    assert parse(["bench"]).find_target is None
    assert parse(["bench", "--find-target"]).find_target is True
    assert parse(["bench", "--no-find-target"]).find_target is False


def _bench_config(monkeypatch, *args: str):
    """The BenchConfig ``pilepick bench ARGS`` builds, caught before any episode runs."""
    from pilepick.bench import benchmark
    from pilepick.cli import build_parser

    seen = {}

    def fake_run(config, backend, address):
        seen["config"] = config
        raise KeyboardInterrupt

    monkeypatch.setattr(benchmark, "run_benchmark", fake_run)
    with pytest.raises(KeyboardInterrupt):
        cli.bench.run(build_parser().parse_args(["bench", *args, "--no-gifs"]))
    return seen["config"]


def test_bench_takes_a_score_threshold_that_reaches_the_config(monkeypatch):
    from pilepick.cli import build_parser

    assert build_parser().parse_args(["bench"]).score_threshold is None
    config = _bench_config(monkeypatch, "--perception", "relook", "--score-threshold", "0.3")
    assert config.score_threshold == 0.3
    assert config.perception_options()["score_threshold"] == 0.3


def test_bench_and_eval_take_a_number_of_proposals():
    from pilepick.cli import build_parser

    parse = build_parser().parse_args
    assert parse(["bench"]).proposals is None
    assert parse(["bench", "--proposals", "200"]).proposals == 200
    assert parse(["eval", "--weights", "w.pt", "--data", "d", "--proposals", "50"]).proposals == 50


def test_bench_and_eval_take_an_occluded_bias_that_reaches_the_perception(monkeypatch):
    from pilepick.cli import build_parser

    parse = build_parser().parse_args
    assert parse(["bench"]).occluded_bias is None
    assert parse(["eval", "--weights", "w.pt", "--data", "d", "--occluded-bias", "0.5"]).occluded_bias == 0.5
    config = _bench_config(monkeypatch, "--perception", "relook", "--occluded-bias", "0.5")
    assert config.perception_options()["occluded_bias"] == 0.5
    from pilepick.bench.episode import BenchConfig
    from pilepick.core.errors import InvalidArgumentError

    with pytest.raises(InvalidArgumentError, match="occluded_bias"):
        BenchConfig(perception="relook", occluded_bias=float("nan"))
