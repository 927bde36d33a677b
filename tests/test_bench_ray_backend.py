"""The Ray backend against a local Ray instance (started once for the module, 2 CPUs)."""

from __future__ import annotations

import pytest

ray = pytest.importorskip("ray")

from pilepick.bench.report import summarise  # noqa: E402
from pilepick.bench.ray_backend import RayBackend  # noqa: E402
from pilepick.bench.benchmark import run_benchmark  # noqa: E402
from pilepick.bench.episode import BenchConfig  # noqa: E402



def _untimed(summary) -> dict:
    return {k: v for k, v in summary.__dict__.items() if k != "wall_time_per_episode"}


def test_ray_gives_the_local_results(ray_instance):
    config = BenchConfig(episodes=2, policies=("greedy", "occlusion"), robot="floating", num_objects=5, workers=2)
    on_ray = run_benchmark(config, progress=False, backend="ray")
    assert ray.is_initialized()  # the module's instance is used, not shut down
    local = run_benchmark(BenchConfig(**{**config.__dict__, "workers": 1}), progress=False)
    assert [(r.policy, r.episode, r.seed) for r in on_ray] == [(r.policy, r.episode, r.seed) for r in local]
    assert [(r.scores, r.picks, r.target) for r in on_ray] == [(r.scores, r.picks, r.target) for r in local]
    for policy in config.policies:
        assert _untimed(summarise(on_ray, policy)) == _untimed(summarise(local, policy))


def test_workers_are_capped_at_the_cluster_cpus(ray_instance):
    with RayBackend(workers=16) as backend:
        assert backend.workers == 2


def test_a_sweep_on_ray_gives_the_local_sweep(ray_instance, tmp_path):
    from pilepick.bench.sweep import SweepGrid, run_sweep

    grid = SweepGrid(policies=("greedy",), num_objects=(4, 5), robot=("floating",), episodes=1, seed=5)
    on_ray = run_sweep(grid, tmp_path / "ray", backend="ray", progress=False)
    local = run_sweep(grid, tmp_path / "local", workers=1, progress=False)
    untimed = [[{k: v for k, v in s.items() if k != "wall_time_per_episode"} for s in r.summaries]
               for r in (on_ray, local)]
    assert untimed[0] == untimed[1] and len(on_ray.ran) == 2
    assert (tmp_path / "ray" / "sweep.md").read_text() == (tmp_path / "local" / "sweep.md").read_text()


def test_the_cli_names_an_unreachable_cluster(tmp_path, capsys):
    from pilepick.cli import main

    out = tmp_path / "bench"
    assert main(["bench", "--backend", "ray", "--address", "127.0.0.1:1", "--episodes", "1", "--no-gifs",
                 "--out", str(out)]) == 2
    assert "no Ray cluster answers at '127.0.0.1:1'" in capsys.readouterr().err and not out.exists()


def test_a_task_failing_on_a_ray_worker_is_retried_then_reported_with_its_seed(ray_instance, tmp_path):
    from segment_helpers import tiny_config

    from pilepick.core.errors import EpisodeFailedError
    from pilepick.segment.model import build_model
    from pilepick.segment.weights import save_weights

    weights = save_weights(tmp_path / "tiny.pt", build_model(tiny_config(), seed=0))
    config = BenchConfig(episodes=1, policies=("greedy",), perception="relook", weights=str(weights),
                         robot="floating", num_objects=4, seed=7, workers=1)  # checked here: the file is fine
    weights.write_bytes(b"")  # ... then it breaks before the Ray worker loads it
    with pytest.raises(EpisodeFailedError) as err:
        run_benchmark(config, progress=False, backend="ray")
    message = str(err.value)
    assert "seed 7, 2 attempts" in message and "empty" in message  # retried once on the worker
