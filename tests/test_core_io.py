"""Tests for pilepick.core.io: the atomic writer and the image files (the format tests are in test_data_coco)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pilepick.core import io
from pilepick.data import coco, items


def test_one_writer_and_the_old_names_still_import() -> None:
    assert coco.atomic_write_bytes is io.atomic_write_bytes
    assert coco.write_rgb is io.write_rgb and coco.read_depth is io.read_depth
    assert items.write_mask is io.write_mask and items.read_mask is io.read_mask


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


def test_mask_round_trip(tmp_path: Path) -> None:
    mask = np.eye(5, dtype=bool)
    io.write_mask(tmp_path / "m.png", mask)
    assert np.array_equal(io.read_mask(tmp_path / "m.png"), mask)
