from __future__ import annotations

import json

import pytest

from pilepick.bench.report import mean_interval, summarise, wilson_interval, write_report
from pilepick.bench.benchmark import run_benchmark
from pilepick.bench.episode import BenchConfig
from pilepick.core.errors import InvalidArgumentError, UnknownNameError


def test_wilson_interval_by_hand():
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-3) and hi == pytest.approx(0.9433, abs=1e-3)
    assert wilson_interval(0, 5)[0] == 0.0 and wilson_interval(5, 5)[1] == 1.0


def test_mean_interval():
    mean, lo, hi = mean_interval([1.0, 2.0, 3.0])
    assert mean == 2.0 and lo < 2.0 < hi


def test_config_validation():
    with pytest.raises(UnknownNameError, match="magic"):
        BenchConfig(policies=("magic",))
    with pytest.raises(UnknownNameError, match="xray"):
        BenchConfig(perception="xray")
    with pytest.raises(InvalidArgumentError):
        BenchConfig(episodes=0)
    with pytest.raises(InvalidArgumentError, match="width 0"):
        BenchConfig(width=0)


def test_the_camera_size_reaches_the_env_and_the_report(tmp_path):
    config = BenchConfig(episodes=1, policies=("occlusion",), robot="floating", num_objects=5, width=160,
                         height=120, workers=1)
    assert (config.env_config().width, config.env_config().height) == (160, 120)
    rows = run_benchmark(config, progress=False)
    write_report(tmp_path, config, rows, gifs=False)
    assert "160 x 120 images" in (tmp_path / "results.md").read_text()
    assert json.loads((tmp_path / "results.json").read_text())["config"]["width"] == 160


def test_a_small_benchmark_writes_its_report(tmp_path):
    config = BenchConfig(episodes=2, policies=("greedy", "occlusion"), robot="floating", num_objects=6,
                         difficulty="occluded", workers=1)
    rows = run_benchmark(config, progress=False)
    assert [(r.policy, r.episode) for r in rows] == [("greedy", 0), ("greedy", 1), ("occlusion", 0), ("occlusion", 1)]
    # Same piles for every policy: the same targets, episode by episode.
    assert [r.target for r in rows[:2]] == [r.target for r in rows[2:]]
    again = run_benchmark(config, progress=False)
    assert [r.scores for r in again] == [r.scores for r in rows]
    summaries = write_report(tmp_path, BenchConfig(**{**config.__dict__, "policies": ("occlusion",)}),
                             [r for r in rows if r.policy == "occlusion"])
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["summary"][0]["policy"] == "occlusion" and len(data["episodes"]) == 2
    assert "| occlusion |" in (tmp_path / "results.md").read_text()
    assert (tmp_path / "success.png").stat().st_size > 1000
    assert (tmp_path / "episode_occlusion.gif").stat().st_size > 1000
    assert summaries[0].episodes == 2 and 0.0 <= summaries[0].success <= 1.0
    assert summarise(rows, "greedy").episodes == 2
    assert data["summary"][0]["order_correct"] == summaries[0].order_correct
    _check_rates_and_order(rows)


def _check_rates_and_order(rows) -> None:
    """The summary's rates are the episodes' means, each of its own score; and on these piles
    (seeds 0 and 1, occluded targets) the planner keeps the order more often than greedy."""
    for policy in ("greedy", "occlusion"):
        mine = [r.scores for r in rows if r.policy == policy]
        summary = summarise(rows, policy)
        assert summary.success == sum(s["success"] for s in mine) / len(mine)
        assert summary.order_correct == sum(s["order_correct"] for s in mine) / len(mine)
        assert all(s["success"] for s in mine if s["order_correct"])  # order_correct includes success
    greedy = [r.scores for r in rows if r.policy == "greedy"]
    # Greedy succeeds on a pile where it broke the order, so the two rates above differ.
    assert [s["success"] for s in greedy] != [s["order_correct"] for s in greedy]
    assert summarise(rows, "greedy").success != summarise(rows, "greedy").order_correct
    # Greedy goes for the visible, occluded target at once; the planner never does.
    assert sum(s["premature_target_picks"] for s in greedy) >= 1
    assert all(r.scores["premature_target_picks"] == 0 for r in rows if r.policy == "occlusion")
    assert summarise(rows, "occlusion").order_correct > summarise(rows, "greedy").order_correct


PARALLEL_SCRIPT = """
from pilepick.bench.benchmark import run_benchmark
from pilepick.bench.episode import BenchConfig
if __name__ == "__main__":
    config = BenchConfig(episodes=2, policies=("occlusion",), robot="floating", num_objects=6, workers=1)
    # Worker processes first: this process must not hold an OpenGL context when they start.
    parallel = run_benchmark(BenchConfig(**{**config.__dict__, "workers": 2}), progress=False)
    serial = run_benchmark(config, progress=False)
    assert [r.scores for r in serial] == [r.scores for r in parallel]
    print("parallel ok")
"""


def test_worker_processes_give_the_serial_results(tmp_path):
    """Run from a fresh interpreter (see test_env.test_async_vector_env_rollout)."""
    import subprocess
    import sys

    script = tmp_path / "parallel.py"
    script.write_text(PARALLEL_SCRIPT)
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and "parallel ok" in done.stdout, done.stderr[-2000:]


def test_relook_perception_runs_from_a_weights_file(tmp_path):
    from pilepick.core.errors import AssetFileError
    from pilepick.segment.config import SegmenterConfig
    from pilepick.segment.model import build_model
    from pilepick.segment.weights import save_weights

    with pytest.raises(AssetFileError, match="pilepick train"):
        BenchConfig(perception="relook", weights=str(tmp_path / "missing.pt"))
    with pytest.raises(InvalidArgumentError, match="learned"):
        BenchConfig(perception="oracle", weights=str(tmp_path / "missing.pt"))
    with pytest.raises(UnknownNameError, match="it takes none"):
        BenchConfig(perception="oracle:target_score_threshold=0.1")
    config = SegmenterConfig.cpu(40, base_width=8, min_size=96, max_size=128, rpn_hidden_channels=32,
                                 mask_channels=32, rpn_pre_nms_test=200, rpn_post_nms_test=20)
    weights = save_weights(tmp_path / "tiny.pt", build_model(config, seed=0))
    with pytest.raises(InvalidArgumentError, match="target_score_threshold"):
        BenchConfig(perception="relook:target_score_threshold=-0.1", weights=str(weights))
    bench = BenchConfig(episodes=1, policies=("occlusion",), perception="relook:target_score_threshold=0.1",
                        weights=str(weights), robot="floating", num_objects=4, workers=1)
    (row,) = run_benchmark(bench, progress=False)
    assert row.policy == "occlusion" and row.picks and set(row.scores) >= {"success", "order_correct"}


def test_a_policy_with_options_is_reported_under_its_spec():
    spec = "occlusion:surface=top,filters=1"
    config = BenchConfig(episodes=1, policies=("occlusion", spec), robot="floating", num_objects=5,
                         difficulty="occluded", workers=1)
    rows = run_benchmark(config, progress=False)
    assert [r.policy for r in rows] == ["occlusion", spec]
    assert summarise(rows, spec).episodes == 1
    with pytest.raises(InvalidArgumentError, match="no episodes of policy 'greedy'"):
        summarise(rows, "greedy")


class _FailingBackend:
    """Every task fails the same way."""

    name = "failing"

    def run(self, tasks):
        from pilepick.bench.episode import EpisodeFailure

        for task in tasks:
            yield task, EpisodeFailure(task, attempts=2, error="ValueError: the same broken setting")


def test_many_failed_episodes_are_counted_not_each_repeated():
    from pilepick.bench.episode import episode_tasks
    from pilepick.bench.benchmark import FAILURES_NAMED, run_tasks
    from pilepick.core.errors import EpisodeFailedError

    tasks = episode_tasks(BenchConfig(episodes=30, policies=("greedy",), seed=100))
    with pytest.raises(EpisodeFailedError) as err:
        run_tasks(tasks, _FailingBackend(), progress=False)
    message = str(err.value)
    assert message.startswith("30 of 30 episodes failed twice")
    assert message.count("the same broken setting") == FAILURES_NAMED
    assert "seed 100, 2 attempts" in message and f"and {30 - FAILURES_NAMED} more" in message
    assert "seeds 105, 106" in message and f"{30 - FAILURES_NAMED} of them with the first one's error" in message


def test_an_image_larger_than_the_offscreen_buffer_is_refused_before_any_episode():
    with pytest.raises(InvalidArgumentError, match="800x600 must be at most 640x480"):
        BenchConfig(width=800, height=600)
