"""The shared ``--objects`` options: ``--max-texture-size`` and ``--max-visual-faces`` reach the loader
(in this process and in the bench's env workers), and a set's warnings are printed once per run."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import warnings
from pathlib import Path

import cv2
import pytest

from pilepick.assets.demo_set import DEMO_OBJECTS, write_demo_set
from pilepick.assets.derived import DEFAULT_MAX_TEXTURE_SIZE, DEFAULT_MAX_VISUAL_FACES
from pilepick.cli import main
from pilepick.cli.objects import add_objects_option, load_objects_arg
from pilepick.core.limits import available_cores


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two demo objects without collision parts: a 3072-face box and a 512-face can, 64 x 64 textures."""
    return write_demo_set(tmp_path_factory.mktemp("objects") / "set", [DEMO_OBJECTS[0], DEMO_OBJECTS[1]])


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser()
    add_objects_option(parser)
    return parser


def test_the_options_default_to_the_librarys_and_take_none() -> None:
    args = _parser().parse_args([])
    assert (args.max_texture_size, args.max_visual_faces) == (DEFAULT_MAX_TEXTURE_SIZE, DEFAULT_MAX_VISUAL_FACES)
    args = _parser().parse_args(["--max-texture-size", "none", "--max-visual-faces", "NONE"])
    assert (args.max_texture_size, args.max_visual_faces) == (None, None)


@pytest.mark.parametrize("argv, message", [
    (["--max-texture-size", "0"], "--max-texture-size: expected an integer >= 1 (pixels) or 'none', got '0'"),
    (["--max-visual-faces", "3"], "--max-visual-faces: expected an integer >= 4 (triangles) or 'none', got '3'"),
    (["--max-visual-faces", "many"], "expected an integer >= 4 (triangles) or 'none', got 'many'"),
])
def test_bad_values_exit_2_naming_the_option(capsys: pytest.CaptureFixture, argv: list[str], message: str) -> None:
    with pytest.raises(SystemExit) as exit_info:
        _parser().parse_args(argv)
    assert exit_info.value.code == 2 and message in capsys.readouterr().err


def test_the_options_reach_the_loader(demo: Path) -> None:
    args = _parser().parse_args(["--objects", str(demo), "--max-texture-size", "16", "--max-visual-faces", "1000"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        box, can = load_objects_arg(args)
        default_box, _ = load_objects_arg(_parser().parse_args(["--objects", str(demo)]))
    assert cv2.imread(str(box.texture)).shape == (16, 16, 3)
    assert box.visual_mesh.parent.name == "meshes" and can.visual_mesh.parent == demo / can.name  # 3072 > 1000 > 512
    assert default_box.visual_mesh.parent == demo / box.name and default_box.texture.parent == demo / box.name


def test_bench_options_reach_the_env_workers(demo: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``pilepick bench`` puts them in its BenchConfig, whose env config (the workers' envs) loads the set with them."""
    import pilepick.bench.benchmark
    from pilepick.env import PilePickEnv

    seen = []

    class Stop(Exception):
        pass

    def fake_run(config, **kwargs):  # noqa: ANN001, ANN202, ARG001
        seen.append(config)
        raise Stop

    monkeypatch.setattr(pilepick.bench.benchmark, "run_benchmark", fake_run)
    with warnings.catch_warnings(), pytest.raises(Stop):
        warnings.simplefilter("ignore", UserWarning)
        main(["bench", "--objects", str(demo), "--allow-duplicates", "--max-texture-size", "16",
              "--max-visual-faces", "none", "--policies", "random", "--episodes", "1"])
    (config,) = seen
    env_config = config.env_config()
    assert (env_config.max_texture_size, env_config.max_visual_faces) == (16, None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        env = PilePickEnv(env_config)
    assert cv2.imread(str(env.catalog[0].texture)).shape == (16, 16, 3)
    env.close()


@pytest.mark.skipif(available_cores() < 2, reason="needs 2 cores for 2 worker processes")
def test_a_bench_with_two_workers_warns_once_about_the_set(demo: Path, tmp_path: Path) -> None:
    argv = ["bench", "--objects", str(demo), "--allow-duplicates", "--num-objects", "3", "--robot", "floating",
            "--difficulty", "any", "--policies", "random", "--episodes", "2", "--workers", "2", "--no-gifs",
            "--out", str(tmp_path / "bench")]
    proc = subprocess.run([sys.executable, "-m", "pilepick.cli", *argv], capture_output=True, text=True, timeout=600,
                          env={**os.environ, "PYTHONWARNINGS": "default"}, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stderr.count("have no collision parts") == 1, proc.stderr[-2000:]
