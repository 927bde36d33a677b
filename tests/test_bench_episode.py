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


def test_config_settings_reach_the_perception_as_a_spec():
    from pilepick.core.errors import UnknownNameError
    from pilepick.perception.registry import parse_perception_spec

    assert CONFIG.perception_options() == {}
    assert BenchConfig(perception="relook", weights="assets/weights/relook.pt").perception_options() == {
        "weights": "assets/weights/relook.pt"}
    spec = "relook:target_score_threshold=0.2,score_threshold=0.3,precision=bf16,find_target=1,proposals=200"
    assert BenchConfig(perception=spec).perception_options() == {}  # the settings stay in the spec
    assert parse_perception_spec(spec)[1] == {"target_score_threshold": 0.2, "score_threshold": 0.3,
                                              "precision": "bf16", "find_target": True, "proposals": 200}
    for bad, match in (("relook:target_score_threshold=1.5", "target_score_threshold"),
                       ("relook:score_threshold=-0.3", "score_threshold"), ("relook:precision=fp16", "'fp16'"),
                       ("relook:find_target=maybe", "find_target"), ("relook:proposals=0", "proposals"),
                       ("relook:proposals=many", "proposals='many'"), ("relook:weights=w.pt", "--weights")):
        with pytest.raises(ValueError, match=match):
            BenchConfig(perception=bad)
    for setting in ("score_threshold=0.3", "precision=bf16", "find_target=1", "proposals=200"):
        with pytest.raises(UnknownNameError, match="it takes none"):  # the oracle runs no model
            BenchConfig(perception=f"oracle:{setting}")
    with pytest.raises(UnknownNameError, match="'colour' in 'relook:colour=red'"):
        BenchConfig(perception="relook:colour=red")


def test_a_config_refuses_a_policy_twice_and_more_episodes_than_it_can_hold():
    from pilepick.core.errors import InvalidArgumentError

    with pytest.raises(InvalidArgumentError, match=r"policies \['greedy', 'occlusion', 'greedy'\] hold 'greedy' twice"):
        BenchConfig(episodes=1, policies=("greedy", "occlusion", "greedy"))
    with pytest.raises(InvalidArgumentError, match="episodes x policies 100002 must be at most 100,000"):
        BenchConfig(episodes=50_001, policies=("greedy", "occlusion"))
    assert BenchConfig(episodes=50_000, policies=("greedy", "occlusion")).episodes == 50_000
