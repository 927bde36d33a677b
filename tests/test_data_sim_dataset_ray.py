"""The Ray backend of the sim dataset build: the same bytes as the local build."""

from __future__ import annotations

import pytest

ray = pytest.importorskip("ray")

from pilepick.data.sim_dataset import SimDatasetConfig, build_sim_dataset  # noqa: E402
from pilepick.core.errors import ClusterUnreachableError, InvalidArgumentError  # noqa: E402



def _files(root) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_ray_build_has_the_local_bytes(ray_instance, tmp_path, catalog):
    config = SimDatasetConfig(num_scenes=4, frames_per_scene=2, num_objects=4, width=160, height=120, seed=3)
    on_ray = build_sim_dataset(tmp_path / "ray", config, catalog=catalog, progress=False, backend="ray")
    local = build_sim_dataset(tmp_path / "local", config, catalog=catalog, progress=False)
    assert on_ray.splits == local.splits and on_ray.num_images >= 4
    ray_files, local_files = _files(tmp_path / "ray"), _files(tmp_path / "local")
    assert sorted(ray_files) == sorted(local_files) and any("depth/" in f for f in ray_files)
    assert ray_files == local_files


def test_an_unreachable_cluster_is_a_clear_error(tmp_path, catalog):
    with pytest.raises(ClusterUnreachableError, match="127.0.0.1:1"):
        build_sim_dataset(tmp_path / "x", SimDatasetConfig(num_scenes=3), catalog=catalog, progress=False,
                          backend="ray", address="127.0.0.1:1")


def test_backend_options_are_checked(tmp_path, catalog):
    with pytest.raises(InvalidArgumentError, match="ray backend"):
        build_sim_dataset(tmp_path / "x", SimDatasetConfig(num_scenes=3), catalog=catalog, progress=False,
                          workers=2)
    with pytest.raises(InvalidArgumentError, match="backend 'dask'"):
        build_sim_dataset(tmp_path / "y", SimDatasetConfig(num_scenes=3), catalog=catalog, progress=False,
                          backend="dask")
