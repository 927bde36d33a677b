"""The scene's memory levers for external objects (scans): serial compiles and the heap trimmed after
each; the catalogs' scenes are built as they always were."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

import pilepick.sim.scene as scene_module
from pilepick.assets import load_catalog, load_external
from pilepick.assets.demo_set import DEMO_OBJECTS, write_demo_set
from pilepick.sim.scene import build_scene, build_spec


@pytest.fixture()
def trims(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    calls: list[int] = []
    monkeypatch.setattr(scene_module, "_return_free_heap", lambda: calls.append(1))
    return calls


def test_catalog_scenes_compile_with_threads_and_no_trim(trims: list[int]) -> None:
    objects = list(load_catalog())[:3]
    assert build_spec(objects).compiler.usethread
    build_scene(objects)
    assert trims == []


def test_external_scenes_compile_serially_then_trim_the_heap(trims: list[int], tmp_path: Path) -> None:
    write_demo_set(tmp_path / "set", DEMO_OBJECTS[:2])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        objects = [*load_external(tmp_path / "set"), load_catalog()[0]]
    assert not build_spec(objects).compiler.usethread
    build_scene(objects)
    assert trims == [1]


def test_the_trim_is_glibcs_or_nothing() -> None:
    trim = scene_module._malloc_trim()
    assert trim is None or callable(trim)
    scene_module._return_free_heap()  # never raises, on any C library
