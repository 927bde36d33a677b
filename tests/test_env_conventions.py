"""PilePick-v0 as RL libraries expect it: registration, episode end, success key, privileged
info, render modes, shaped reward, copying, bad actions, and the torch / fork process guards."""

from __future__ import annotations

import copy
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest

import pilepick
from pilepick.env import EnvConfig, PilePickEnv
from pilepick.core.errors import EpisodeEndedError, InvalidArgumentError, NotCopyableError, UnknownNameError

FAST = dict(robot="floating", num_objects=3)
CENTRE = np.array([120, 160])


def _run_fresh(code: str, timeout: float = 180) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter (a process that has not rendered or imported torch yet)."""
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=timeout)


def test_an_unset_or_empty_mujoco_gl_becomes_egl_and_a_chosen_one_is_kept():
    import os

    code = """
        import os, pilepick
        print(os.environ["MUJOCO_GL"])
        if os.environ["MUJOCO_GL"] == "egl":
            from pilepick.sim.pile import make_pile
            from pilepick.sim.render import SceneRenderer
            print(SceneRenderer(make_pile(seed=0, num_objects=2).scene).rgb("top").shape)
    """
    for value, expected in (("", "egl\n(240, 320, 3)"), (None, "egl\n(240, 320, 3)"), ("osmesa", "osmesa")):
        env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
        if value is not None:
            env["MUJOCO_GL"] = value
        proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                              timeout=180, env=env)
        assert proc.returncode == 0 and proc.stdout.strip() == expected, (value, proc.stderr[-2000:])


def test_torch_optimizer_after_a_render_does_not_crash():
    # Without the guard in pilepick/__init__ this segfaults (rc -11) inside torch._dynamo / triton.
    proc = _run_fresh("""
        import gymnasium as gym, numpy as np, pilepick
        env = gym.make("PilePick-v0", robot="floating", num_objects=3, render_mode="rgb_array")
        env.reset(seed=0); env.render()
        import torch
        net = torch.nn.Linear(3, 1)
        opt = torch.optim.Adam(net.parameters())
        net(torch.ones(3)).sum().backward(); opt.step()
        env.step(np.array([120, 160]))
        print("ok")
    """)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-2000:]


def test_fork_after_render_fails_fast_and_spawn_works():
    proc = _run_fresh("""
        import time, gymnasium as gym, numpy as np, pilepick
        from pilepick.core.errors import RenderContextError
        # "pilepick:" imports pilepick in a spawned worker, which registers the id there too
        make = lambda: gym.make("pilepick:PilePick-v0", robot="floating", num_objects=3)
        parent = make(); parent.reset(seed=0)  # the parent has rendered
        venv = gym.vector.AsyncVectorEnv([make], context="fork")
        t0 = time.perf_counter()
        try:
            venv.reset(seed=0)
        except RenderContextError as exc:
            assert "spawn" in str(exc)
            print("fork refused in", round(time.perf_counter() - t0, 1))
        venv.close()
        venv = gym.vector.AsyncVectorEnv([make], context="spawn")
        obs, info = venv.reset(seed=0)
        obs, reward, term, trunc, info = venv.step(np.array([[120, 160]]))
        venv.close()
        print("spawn ok", reward.shape)
    """)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.strip().splitlines()
    assert lines[0].startswith("fork refused in") and float(lines[0].split()[-1]) < 10
    assert lines[1] == "spawn ok (1,)"


def test_depth_observation_is_an_image_with_one_channel():
    env = PilePickEnv(**FAST)
    obs, _ = env.reset(seed=0)
    assert obs["depth"].shape == (240, 320, 1) == env.observation_space["depth"].shape
    assert obs["depth"].dtype == np.float32 and 0.5 < float(np.median(obs["depth"])) < 2.0
    env.close()


def test_registered_ids_variants_and_episode_limit():
    for name, overrides in pilepick.VARIANTS.items():
        for env_id in (name, f"pilepick/{name}"):
            spec = gym.spec(env_id)
            assert spec.max_episode_steps == pilepick.MAX_EPISODE_STEPS == EnvConfig().num_objects
            assert spec.kwargs == overrides
    env = gym.make("pilepick/PilePickFloatingOccluded-v0", num_objects=3)
    assert env.unwrapped.config.robot == "floating" and env.unwrapped.config.difficulty == "occluded"
    env.close()


def test_env_checker_passes_with_the_spec_and_every_render_mode():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("PilePickFloating-v0", num_objects=3, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)  # with a spec: rgb_array_list is checked too
    env.close()


def _ended_env(**kw) -> tuple[PilePickEnv, dict]:
    env = PilePickEnv(pick_budget=1, **FAST, **kw)
    env.reset(seed=0)
    *_, truncated_or_done, info = env.step(CENTRE)
    return env, info


def test_stepping_after_the_end_raises_until_reset():
    env, info = _ended_env()
    assert info["scores"]["num_picks"] == 1
    with pytest.raises(EpisodeEndedError, match="reset"):
        env.step(CENTRE)
    env.reset(seed=1)
    env.step(CENTRE)  # a new episode steps again
    env.close()


def test_info_has_is_success_beside_the_scores():
    env = PilePickEnv(**FAST)
    _, info = env.reset(seed=0)
    assert info["is_success"] is False
    for _ in range(3):
        target = info["ground_truth"].visible[info["target_index"]] if info["target_index"] >= 0 else None
        rows, cols = np.nonzero(target)
        _, _, terminated, truncated, info = env.step(np.array([rows.mean(), cols.mean()], int))
        assert info["is_success"] == info["scores"]["success"]
        if terminated or truncated:
            break
    env.close()


def test_unprivileged_env_gives_the_same_observations_without_ground_truth():
    actions = [CENTRE, np.array([100, 150]), np.array([140, 180])]
    traces = []
    for privileged in (True, False):
        env = PilePickEnv(privileged=privileged, **FAST)
        obs, info = env.reset(seed=3)
        trace = [obs["rgb"].tobytes(), obs["depth"].tobytes()]
        assert ("ground_truth" in info) == privileged
        for a in actions:
            obs, reward, terminated, truncated, info = env.step(a)
            trace += [obs["rgb"].tobytes(), obs["depth"].tobytes(), reward, terminated, truncated,
                      info["is_success"], info["target_index"], info["scores"]["num_picks"]]
            assert ("ground_truth" in info) == privileged
            assert (info["scores"]["order_correct"] is None) == (not privileged)
            if terminated or truncated:
                break
        traces.append(trace)
        env.close()
    assert traces[0] == traces[1]


def test_shaped_reward_needs_privileged_info():
    with pytest.raises(InvalidArgumentError, match="privileged"):
        EnvConfig(reward="shaped", privileged=False)
    with pytest.raises(UnknownNameError, match="reward"):
        EnvConfig(reward="dense")


def test_shaped_reward_penalises_order_breaking_picks_only():
    rewards = {}
    for reward in ("sparse", "shaped"):
        env = PilePickEnv(reward=reward, order_penalty=0.25, **FAST)
        env.reset(seed=0)
        _, rewards[reward], *_ = env.step(np.array([5, 5]))  # the bin's rim: lifts nothing, breaks the order
        env.close()
    assert rewards["sparse"] == pytest.approx(-0.02)
    assert rewards["shaped"] == pytest.approx(-0.02 - 0.25)


def test_rgb_array_list_renders_the_motion_of_each_pick():
    env = PilePickEnv(render_mode="rgb_array_list", render_every=20, **FAST)
    env.reset(seed=0)
    assert len(env.render()) == 1  # the start
    env.step(CENTRE)
    frames = env.render()
    assert len(frames) > 3 and all(f.shape == (240, 320, 3) and f.dtype == np.uint8 for f in frames)
    assert env.render() == []  # each frame once
    env.close()


def test_deepcopy_raises_a_clear_error():
    env = gym.make("PilePick-v0", **FAST)
    env.reset(seed=0)
    with pytest.raises(NotCopyableError, match="cannot be copied"):
        copy.deepcopy(env)
    env.step(CENTRE)  # the original is unharmed
    env.close()


@pytest.mark.parametrize("action", [
    np.array([np.timedelta64(1, "s"), np.timedelta64(2, "s")]),
    [True, 5], (5, False), np.array([True, True]),
    [[1, 2], [3]], [1, [2, 3]], "ab", None, [1.0, 2.0], np.array([1, 2], dtype=object), [1, 2, 3],
])
def test_invalid_actions_raise_the_named_error(action):
    env = PilePickEnv(**FAST)
    env.reset(seed=0)
    with pytest.raises(InvalidArgumentError, match="action"):
        env.step(action)
    _, _, _, _, info = env.step(CENTRE)  # the state is not corrupted
    assert info["scores"]["num_picks"] == 1
    env.close()


@pytest.mark.parametrize("seed", [-1, 1.5, True])
def test_bad_reset_seed_raises_the_named_error(seed):
    env = PilePickEnv(**FAST)
    with pytest.raises(InvalidArgumentError, match="seed"):
        env.reset(seed=seed)


@pytest.mark.parametrize("field,value", [("width", 0), ("height", -1), ("render_every", 0), ("pick_budget", 0)])
def test_bad_config_values_raise(field, value):
    with pytest.raises(InvalidArgumentError, match=field):
        EnvConfig(**{field: value})
