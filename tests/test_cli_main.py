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


def test_bench_takes_the_relook_settings_as_a_spec(monkeypatch):
    spec = "relook:score_threshold=0.3,target_score_threshold=0.1,proposals=200,occluded_bias=0.5,find_target=1"
    config = _bench_config(monkeypatch, "--perception", spec)
    assert config.perception == spec and config.perception_options() == {}


@pytest.mark.parametrize("command,flag", [(["bench"], flag) for flag in (
    "--score-threshold", "--target-threshold", "--precision", "--proposals", "--occluded-bias", "--find-target")]
    + [(["eval", "--weights", "w.pt", "--data", "d"], flag) for flag in (
        "--score-threshold", "--precision", "--proposals", "--occluded-bias")])
def test_the_relook_flags_gave_way_to_the_spec(capsys, command, flag):
    with pytest.raises(SystemExit) as exc:
        main([*command, flag, "1"])
    assert exc.value.code == 2 and f"unrecognized arguments: {flag}" in _error(capsys)


def test_eval_takes_the_relook_settings_as_a_list():
    from pilepick.cli import build_parser

    args = build_parser().parse_args(["eval", "--weights", "w.pt", "--data", "d", "--settings", "proposals=50"])
    assert args.settings == "proposals=50"


@pytest.mark.parametrize("spec,words", [
    ("relook:proposals=many", "perception option proposals='many' in 'relook:proposals=many' does not parse"),
    ("relook:colour=red", "perception option 'colour' in 'relook:colour=red' is not one of"),
    ("relook:proposals", "perception option 'proposals' in 'relook:proposals' is not KEY=VALUE"),
    ("relook:proposals=0", "proposals must be an int >= 1, got 0"),
    ("relook:weights=w.pt", "give it as its own argument (--weights)"),
    ("oracle:proposals=200", "perception option 'proposals' in 'oracle:proposals=200' is not one of its options"),
])
def test_bad_relook_settings_exit_2_in_one_line(capsys, spec, words):
    assert main(["bench", "--perception", spec, "--no-gifs"]) == 2
    err = _error(capsys)
    assert words in err and len(err.strip().splitlines()) == 1, err


# --- bounds (pilepick.core.limits), checked before any work -------------------------------------

def test_threads_and_workers_above_the_cores_exit_2_before_any_work(capsys):
    from pilepick.core.limits import available_cores

    too_many = str(available_cores() + 1)
    for argv in (["eval", "--threads", "100000", "--weights", "missing.pt", "--data", "missing"],
                 ["train", "--threads", "100000", "--synthetic", "--out", "x"],
                 ["eval", "--threads", too_many, "--weights", "missing.pt", "--data", "missing"],
                 ["bench", "--workers", "5000"], ["sweep", "--workers", too_many],
                 ["dataset", "sim", "--num-scenes", "3", "--backend", "ray", "--workers", "5000", "--out", "x"]):
        assert main(argv) == 2, argv
        err = _error(capsys)
        assert f"must be at most {available_cores()}: this machine gives this process" in err, err
        assert "missing" not in err  # refused before any file is read


def test_workers_of_a_ray_cluster_are_left_to_the_cluster():
    args = cli.build_parser().parse_args(["bench", "--backend", "ray", "--address", "10.0.0.1:6379",
                                          "--workers", "5000"])
    assert cli.check_ranges(args) is None  # the backend takes at most the cluster's CPUs


def test_episode_and_batch_counts_above_their_caps_exit_2_with_the_reason(capsys):
    assert main(["bench", "--episodes", "1000000000000"]) == 2
    assert "--episodes 1000000000000 must be at most 100,000: every episode's row is kept" in _error(capsys)
    assert main(["sweep", "--episodes", "1000000000000"]) == 2
    assert "must be at most 100,000" in _error(capsys)
    assert main(["train", "--batch-size", "100000", "--synthetic", "--out", "x"]) == 2
    assert "--batch-size 100000 must be at most 64: a step holds every image of its batch" in _error(capsys)


@pytest.mark.parametrize("argv", [["bench", "--out", ""], ["pile", "--out", " "], ["show", "", "--out", "x.png"],
                                  ["dataset", "sim", "--num-scenes", "3", "--out", ""],
                                  ["weights", "w.pt", "--half", ""]])
def test_an_empty_path_is_a_usage_error_not_the_current_folder(tmp_path: Path, monkeypatch, capsys, argv):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert "is an empty path; name a file or folder" in _error(capsys)
    assert list(tmp_path.iterdir()) == []  # nothing written into the current folder


# --- interrupts, warnings, OS errors without a path ---------------------------------------------

def test_ctrl_c_prints_one_line_and_exits_130(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli.bench, "run", interrupted)
    assert main(["bench"]) == 130
    assert _error(capsys) == "pilepick bench: interrupted\n"


def test_pilepicks_warnings_are_one_line(monkeypatch, capsys):
    import warnings

    def warns(args):
        from pilepick.data import sim_dataset  # any pilepick module: the warning's origin

        warnings.warn_explicit("the warm-up is longer than the run", UserWarning, sim_dataset.__file__, 1)
        return 0

    monkeypatch.setattr(cli.bench, "run", warns)
    assert main(["bench"]) == 0
    assert _error(capsys) == "pilepick bench: warning: the warm-up is longer than the run\n"


def test_an_os_error_without_a_path_names_the_output(monkeypatch, capsys):
    import errno

    def disk_full(args):
        raise OSError(errno.ENOSPC, "No space left on device")  # what a failed write() raises: no file name

    monkeypatch.setattr(cli.bench, "run", disk_full)
    assert main(["bench", "--out", "out/b"]) == 2
    assert "pilepick bench: error: No space left on device (while writing out/b)" in _error(capsys)


def _interrupt(argv: list[str], ready, stderr: Path, timeout: float = 120) -> int:
    """Run ``pilepick ARGV`` (stderr to the file ``stderr``) in a fresh process group, wait until
    ``ready()``, send SIGINT to the whole group as a terminal's Ctrl-C does; its exit status."""
    import os
    import signal
    import subprocess
    import sys
    import time

    with stderr.open("w") as log:
        proc = subprocess.Popen([sys.executable, "-m", "pilepick.cli", *argv], stdout=subprocess.DEVNULL,
                                stderr=log, start_new_session=True)
    try:
        deadline = time.monotonic() + timeout
        while proc.poll() is None and not ready() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert proc.poll() is None and ready(), f"the command did not start its work in time: {stderr.read_text()}"
        os.killpg(proc.pid, signal.SIGINT)
        return proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def test_ctrl_c_on_a_dataset_build_exits_130_and_leaves_no_partial_file(tmp_path: Path):
    out, log = tmp_path / "data", tmp_path / "stderr"
    images = out / "train" / "images"
    rc = _interrupt(["dataset", "sim", "--num-scenes", "400", "--out", str(out), "--no-progress"],
                    lambda: images.is_dir() and any(images.iterdir()), log)
    err = log.read_text()
    assert rc == 130, err
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "pilepick dataset: interrupted"
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]  # atomic writes: no half-written file
    assert not (out / "dataset.json").exists() and (out / "building.json").is_file()  # resumable (--resume)


def _with_stdout_reader_gone(argv: list[str]) -> "subprocess.CompletedProcess[str]":
    """Run ``argv`` with stdout a pipe whose reader has already gone (``... | head`` after ``head``
    exits), so that its first write fails: deterministic, unlike a reader that closes mid-output."""
    import os
    import subprocess

    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        return subprocess.run(argv, stdout=write_end, stderr=subprocess.PIPE, text=True, timeout=300,
                              cwd=Path(__file__).resolve().parents[1])
    finally:
        os.close(write_end)


@pytest.mark.parametrize("argv", [
    ["-m", "pilepick.cli", "weights", "assets/weights/trunk.pt"],
    ["benchmarks/segment_tables.py", "--report"],  # the scripts end in benchmarks/common.py's run_script
    ["benchmarks/picking_table.py", "--report"],
])
def test_a_closed_stdout_ends_the_cli_and_the_scripts_quietly_with_141(argv):
    import sys

    done = _with_stdout_reader_gone([sys.executable, *argv])
    assert done.stderr == "" and done.returncode == 141


def test_a_broken_pipe_that_is_not_stdout_is_an_error(monkeypatch, capsys):
    def worker_gone(args):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(cli.bench, "run", worker_gone)
    assert main(["bench", "--out", "out/x"]) == 2
    assert "pilepick bench: error: Broken pipe" in _error(capsys)
