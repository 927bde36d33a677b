"""Tests for pilepick.core.io: the atomic writer and the image files (the annotation format's tests are in
test_data_annotations)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from pilepick.core import io
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError

H, W = 24, 32


def test_atomic_write_leaves_no_temporary_file(tmp_path: Path) -> None:
    path = tmp_path / "a" / "b.bin"
    io.atomic_write_bytes(path, b"one")
    io.atomic_write_bytes(path, b"two")
    assert path.read_bytes() == b"two"
    assert [p.name for p in path.parent.iterdir()] == ["b.bin"]


def test_failed_write_keeps_the_old_file(tmp_path: Path) -> None:
    path = tmp_path / "b.bin"
    io.atomic_write_bytes(path, b"old")
    with pytest.raises(TypeError):
        io.atomic_write_bytes(path, "not bytes")  # type: ignore[arg-type]
    assert path.read_bytes() == b"old" and len(list(tmp_path.iterdir())) == 1


def test_a_full_disk_names_the_file_and_keeps_the_old_one(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "b.bin"
    io.atomic_write_bytes(path, b"old")

    def full(fd: int) -> None:
        raise OSError(28, "No space left on device")  # as os.fsync reports it: no file name

    monkeypatch.setattr(io.os, "fsync", full)
    with pytest.raises(OSError, match="No space left on device") as caught:
        io.atomic_write_bytes(path, b"new")
    assert caught.value.filename == str(path)
    assert path.read_bytes() == b"old" and len(list(tmp_path.iterdir())) == 1
    monkeypatch.setattr(io.os, "fsync", lambda fd: (_ for _ in ()).throw(OSError("disk full")))  # no errno
    with pytest.raises(OSError, match="^disk full$"):  # its text is kept as it is
        io.atomic_write_bytes(path, b"new")


def test_mask_round_trip(tmp_path: Path) -> None:
    mask = np.eye(5, dtype=bool)
    io.write_mask(tmp_path / "m.png", mask)
    assert np.array_equal(io.read_mask(tmp_path / "m.png"), mask)


# --- RGB and depth images ------------------------------------------------------------------


def test_rgb_round_trip_exact(tmp_path: Path) -> None:
    rgb = np.random.default_rng(0).integers(0, 256, (H, W, 3), dtype=np.uint8)
    path = tmp_path / "rgb" / "0.png"
    io.write_rgb(path, rgb)
    back = io.read_rgb(path)
    assert back.dtype == np.uint8 and np.array_equal(back, rgb)
    # channel order on disk is the usual PNG RGB (cv2 reads it as BGR)
    assert np.array_equal(cv2.imread(str(path))[..., ::-1], rgb)


def test_depth_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.0, 65.535, (H, W))
    depth[0, 0] = np.nan
    depth[0, 1] = np.inf
    depth[0, 2] = 65.535
    path = tmp_path / "d.png"
    io.write_depth(path, depth.astype(np.float32))
    back = io.read_depth(path)
    assert back.dtype == np.float32 and back.shape == (H, W)
    assert back[0, 0] == 0 and back[0, 1] == 0
    assert back[0, 2] == pytest.approx(65.535)
    finite = np.isfinite(depth)
    assert np.abs(back[finite] - depth[finite]).max() <= 0.5e-3 + 1e-5
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert raw.dtype == np.uint16 and raw[0, 2] == 65535


@pytest.mark.parametrize(
    ("depth", "match"),
    [
        (np.full((2, 2), -0.1), "-0.1"),
        (np.full((2, 2), -np.inf), ">= 0"),
        (np.full((2, 2), 70.0), "65.535.*70.0"),
        (np.zeros((2, 2, 1)), r"\(2, 2, 1\)"),
        (np.zeros((2, 2), np.uint16), "uint16"),
    ],
)
def test_write_depth_rejects_bad_values(tmp_path: Path, depth: np.ndarray, match: str) -> None:
    with pytest.raises(InvalidArgumentError, match=match):
        io.write_depth(tmp_path / "d.png", depth)
    assert not (tmp_path / "d.png").exists()


def test_write_rgb_rejects_bad_input(tmp_path: Path) -> None:
    with pytest.raises(InvalidArgumentError, match="float64"):
        io.write_rgb(tmp_path / "a.png", np.zeros((2, 2, 3)))
    with pytest.raises(InvalidArgumentError, match=r"\(2, 2\)"):
        io.write_rgb(tmp_path / "a.png", np.zeros((2, 2), np.uint8))
    with pytest.raises(InvalidArgumentError, match="a.jpg.*'.png'"):
        io.write_rgb(tmp_path / "a.jpg", np.zeros((2, 2, 3), np.uint8))


def test_image_readers_missing_and_corrupt(tmp_path: Path) -> None:
    with pytest.raises(AssetFileError, match="missing.png"):
        io.read_rgb(tmp_path / "missing.png")
    with pytest.raises(AssetFileError, match="missing.png"):
        io.read_depth(tmp_path / "missing.png")
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not a png at all")
    with pytest.raises(CorruptFileError, match="junk.png"):
        io.read_rgb(junk)
    with pytest.raises(CorruptFileError, match="junk.png"):
        io.read_depth(junk)
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    with pytest.raises(CorruptFileError, match="empty.png"):
        io.read_rgb(empty)


def test_image_readers_reject_wrong_kind(tmp_path: Path) -> None:
    io.write_rgb(tmp_path / "rgb.png", np.zeros((4, 4, 3), np.uint8))
    io.write_depth(tmp_path / "depth.png", np.ones((4, 4)))
    with pytest.raises(CorruptFileError, match="depth.png.*uint16"):
        io.read_rgb(tmp_path / "depth.png")
    with pytest.raises(CorruptFileError, match="rgb.png.*uint8 with 3 channel"):
        io.read_depth(tmp_path / "rgb.png")


def test_read_rgb_converts_grey(tmp_path: Path) -> None:
    grey = np.arange(16, dtype=np.uint8).reshape(4, 4)
    cv2.imwrite(str(tmp_path / "g.png"), grey)
    rgb = io.read_rgb(tmp_path / "g.png")
    assert rgb.shape == (4, 4, 3) and np.array_equal(rgb[..., 1], grey)


def test_stdout_closed_only_when_stdout_has_no_reader(tmp_path: Path) -> None:
    import os
    import subprocess
    import sys

    probe = "from pilepick.core.io import stdout_closed; import sys; sys.exit(10 + stdout_closed())"
    with (tmp_path / "out.txt").open("w") as a_file:
        assert subprocess.run([sys.executable, "-c", probe], stdout=a_file, timeout=120).returncode == 10
    read_end, write_end = os.pipe()
    try:
        assert subprocess.run([sys.executable, "-c", probe], stdout=write_end, timeout=120).returncode == 10
        os.close(read_end)
        assert subprocess.run([sys.executable, "-c", probe], stdout=write_end, timeout=120).returncode == 11
    finally:
        os.close(write_end)
