"""Shared fixtures: the committed catalog and a few cached piles (built once per test session)."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

os.environ.setdefault("MUJOCO_GL", "egl")
# Derived files (capped textures, hulls) go to a cache of this session, never the user's.
os.environ["PILEPICK_CACHE"] = tempfile.mkdtemp(prefix="pilepick-test-cache-")
atexit.register(shutil.rmtree, os.environ["PILEPICK_CACHE"], True)

import pytest  # noqa: E402

from pilepick.assets import Catalog, load_catalog  # noqa: E402
from pilepick.sim.pile import Pile, make_pile  # noqa: E402


@pytest.fixture(scope="session")
def catalog() -> Catalog:
    return load_catalog()


@pytest.fixture(scope="session")
def pile12(catalog: Catalog) -> Pile:
    """A 12-object pile, seed 0. Treat as read-only."""
    return make_pile(0, 12, catalog=catalog)


@pytest.fixture(scope="session")
def small_set(tmp_path_factory: pytest.TempPathFactory):
    """A 3-object external set (soup can, foam ball, iron block) in the obj2mjcf layout. Read-only."""
    from pilepick.assets.demo_set import DEMO_OBJECTS, write_demo_set

    wanted = ("soup_can", "foam_ball", "iron_block")
    return write_demo_set(tmp_path_factory.mktemp("small_set"), [o for o in DEMO_OBJECTS if o.name in wanted])


@pytest.fixture(scope="module")
def ray_instance():
    """A local Ray instance with 2 CPUs for one test module (started and stopped around it)."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR")
    yield
    ray.shutdown()
