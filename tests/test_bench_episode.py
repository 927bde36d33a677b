from __future__ import annotations

import pytest

from pilepick.bench.episode import BenchConfig, EpisodeFailure, EpisodeTask, EpisodeWorker, run_episode
from pilepick.bench.report import GifRecorder
from pilepick.env.pilepick_env import PilePickEnv
from pilepick.perception.oracle import OraclePerception
from pilepick.policies.registry import make_policy

CONFIG = BenchConfig(episodes=1, policies=("occlusion",), robot="floating", num_objects=5, seed=2, workers=1)


def test_the_recorder_hook_films_the_same_episode():
    env = PilePickEnv(CONFIG.env_config())
    try:
        plain = run_episode(env, make_policy("occlusion"), OraclePerception(), seed=2)
        recorder = GifRecorder(every=20)
        filmed = run_episode(env, make_policy("occlusion"), OraclePerception(), seed=2, recorder=recorder)
        assert not env.robot.tick_callbacks  # the recorder detached at the end
    finally:
        env.close()
    assert (filmed.scores, filmed.picks, filmed.target) == (plain.scores, plain.picks, plain.target)
    assert len(recorder.frames) >= 3 and recorder.frames[0].shape[2] == 3  # start, motion, end


def test_a_failing_episode_is_retried_once_then_reported_with_its_seed(monkeypatch):
    calls = []

    def broken_step(self, action):
        calls.append(action)
        raise RuntimeError("the suction cup fell off")

    monkeypatch.setattr(PilePickEnv, "step", broken_step)
    worker = EpisodeWorker()
    try:
        result = worker.run(EpisodeTask(CONFIG, "greedy", 0))
    finally:
        worker.close()
    assert isinstance(result, EpisodeFailure) and result.attempts == 2 and len(calls) == 2
    assert "seed 2" in result.describe() and "RuntimeError: the suction cup fell off" in result.describe()
    assert "broken_step" in result.traceback


def test_config_options_reach_the_perception():
    assert CONFIG.perception_options() == {}
    with pytest.raises(ValueError, match="target_threshold"):
        BenchConfig(perception="relook", target_threshold=1.5)
    assert BenchConfig(perception="relook", target_threshold=0.2).perception_options() == {
        "target_score_threshold": 0.2}
    assert BenchConfig(perception="relook", score_threshold=0.3).perception_options() == {"score_threshold": 0.3}
    with pytest.raises(ValueError, match="score_threshold"):
        BenchConfig(perception="relook", score_threshold=-0.3)
    with pytest.raises(ValueError, match="learned"):
        BenchConfig(perception="oracle", score_threshold=0.3)  # the oracle has no scores to threshold
    assert BenchConfig(perception="relook", precision="bf16").perception_options() == {"precision": "bf16"}
    with pytest.raises(ValueError, match="'fp16'"):
        BenchConfig(perception="relook", precision="fp16")
    with pytest.raises(ValueError, match="precision"):
        BenchConfig(perception="oracle", precision="bf16")  # the oracle runs no model
    assert BenchConfig(perception="relook", find_target=True).perception_options() == {"find_target": True}
    with pytest.raises(ValueError, match="find_target"):
        BenchConfig(perception="relook", find_target="yes")
    with pytest.raises(ValueError, match="find_target"):
        BenchConfig(perception="oracle", find_target=True)
    assert BenchConfig(perception="relook", proposals=200).perception_options() == {"proposals": 200}
    with pytest.raises(ValueError, match="proposals"):
        BenchConfig(perception="relook", proposals=0)
    with pytest.raises(ValueError, match="proposals"):
        BenchConfig(perception="oracle", proposals=200)
