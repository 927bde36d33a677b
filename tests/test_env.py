from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pilepick  # noqa: F401  (registers PilePick-v0)
from pilepick.env import EnvConfig, PilePickEnv
from pilepick.core.errors import InvalidArgumentError, UnknownNameError
from pilepick.perception.oracle import OraclePerception
from pilepick.policies.registry import POLICIES, make_policy

FAST = dict(robot="floating", num_objects=6)


def test_make_by_id_and_by_module_path():
    for env_id in ("PilePick-v0", "pilepick:PilePick-v0"):
        env = gym.make(env_id, **FAST)
        assert isinstance(env.unwrapped, PilePickEnv)
        env.close()


def test_passes_gymnasiums_env_checker_including_render():
    env = PilePickEnv(render_mode="rgb_array", **FAST)
    check_env(env, skip_render_check=False)
    env.close()


def _rollout(env: PilePickEnv, seed: int, actions: list[np.ndarray]) -> list:
    obs, info = env.reset(seed=seed)
    trace = [obs["rgb"].tobytes(), obs["depth"].tobytes(), int(obs["target"])]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        trace += [obs["rgb"].tobytes(), reward, terminated, truncated, info["scores"]]
        if terminated or truncated:
            break
    return trace


def test_same_seed_same_actions_same_observations_and_scores():
    actions = [np.array([120, 160]), np.array([100, 150]), np.array([140, 180])]
    a = _rollout(PilePickEnv(**FAST), 5, actions)
    b = _rollout(PilePickEnv(**FAST), 5, actions)
    assert a == b


def test_different_seeds_give_different_piles():
    env = PilePickEnv(**FAST)
    first, _ = env.reset(seed=1)
    second, _ = env.reset(seed=2)
    assert first["rgb"].tobytes() != second["rgb"].tobytes()


@pytest.mark.parametrize("action, message", [
    (np.array([240, 10]), "outside"), (np.array([-1, 10]), "outside"), (np.array([5, 320]), "outside"),
    (np.array([1, 2, 3]), "shape"), (np.array([[1, 2]]), "shape"), (np.array([1.5, 2.0]), "dtype"),
])
def test_invalid_actions_raise(action, message):
    env = PilePickEnv(**FAST)
    env.reset(seed=0)
    with pytest.raises(InvalidArgumentError, match=message):
        env.step(action)


def test_step_before_reset_and_bad_options():
    env = PilePickEnv(**FAST)
    with pytest.raises(InvalidArgumentError, match="reset"):
        env.step(np.array([1, 1]))
    with pytest.raises(InvalidArgumentError, match="bogus"):
        env.reset(seed=0, options={"bogus": 1})
    with pytest.raises(UnknownNameError, match="hard"):
        env.reset(seed=0, options={"difficulty": "hard"})
    with pytest.raises(UnknownNameError, match="kuka"):
        PilePickEnv(robot="kuka")


def test_reset_options_choose_the_pile_and_target():
    env = PilePickEnv(**FAST)
    obs, info = env.reset(seed=0, options={"classes": ["tissue_box", "duct_tape", "windex"], "target": "windex"})
    assert sorted(info["ground_truth"].names) == ["duct_tape", "tissue_box", "windex"]
    assert info["ground_truth"].names[info["target_index"]] == "windex"
    assert int(obs["target"]) == env.catalog.get("windex").class_id
    with pytest.raises(InvalidArgumentError, match="marbles"):
        env.reset(seed=0, options={"classes": ["tissue_box", "duct_tape"], "target": "marbles"})


def test_occluded_difficulty_gives_occluded_targets():
    env = PilePickEnv(difficulty="occluded", robot="floating", num_objects=10)
    for seed in range(3):
        _, info = env.reset(seed=seed)
        gt, k = info["ground_truth"], info["target_index"]
        amodal = (gt.visible[k] | gt.occluded[k]).sum()
        assert gt.occluded[k].sum() / amodal >= 0.3


def test_info_carries_privileged_ground_truth():
    env = PilePickEnv(**FAST)
    obs, info = env.reset(seed=3)
    gt = info["ground_truth"]
    n = len(gt.names)
    assert gt.visible.shape == gt.occluded.shape == (n, 240, 320)
    assert not (gt.visible & gt.occluded).any()
    assert gt.occlusion.occludes.shape == (n, n) and gt.support.rests_on.shape == (n, n)
    np.testing.assert_array_equal(gt.class_ids, [env.catalog.get(name).class_id for name in gt.names])
    assert info["pick"] is None and info["scores"]["num_picks"] == 0
    bin_mask = obs["bin_mask"]
    assert bin_mask.dtype == np.int8 and bin_mask.shape == (240, 320) and 0.3 < bin_mask.mean() < 0.5
    assert not (gt.visible.any(axis=0) & (bin_mask == 0))[60:180, 100:220].any()  # the middle is in the bin


def test_picking_the_target_directly_ends_the_episode_with_success():
    env = PilePickEnv(**FAST)
    obs, info = env.reset(seed=0, options={"classes": ["tissue_box"], "target": "tissue_box"})
    perceived = OraclePerception().perceive(obs, info)
    assert perceived.exact  # the ground truth's masks
    action = make_policy("greedy").act(obs, perceived)
    obs, reward, terminated, truncated, info = env.step(action)
    assert terminated and not truncated
    assert info["scores"]["success"] and info["scores"]["order_correct"]
    assert reward == pytest.approx(env.config.success_reward - env.config.pick_cost)


def test_a_pick_config_sets_every_pick_of_the_env():
    from dataclasses import replace

    from pilepick.robot.pick import FLOATING_PICK

    def first_pick(**kw):
        env = PilePickEnv(**FAST, **kw)
        obs, info = env.reset(seed=0, options={"classes": ["tissue_box"], "target": "tissue_box"})
        _, _, _, _, info = env.step(make_policy("greedy").act(obs, OraclePerception().perceive(obs, info)))
        return info["pick"]

    default = first_pick()
    slow = first_pick(pick=replace(FLOATING_PICK, carry_speed=0.2))
    assert default.success and slow.success
    assert slow.sim_time > default.sim_time + 0.5  # the carry of about 0.5 m took 5x as long
    with pytest.raises(InvalidArgumentError, match="PickConfig"):
        EnvConfig(pick={"carry_speed": 0.2})


def test_the_pick_budget_truncates():
    env = PilePickEnv(pick_budget=1, **FAST)
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(np.array([0, 0]))  # the floor outside the bin
    assert truncated and not terminated and info["scores"]["num_picks"] == 1


def _picked_object(truth, action) -> int:
    """The one object (position in ``truth``) whose visible mask holds the pick pixel."""
    on = [k for k in range(len(truth.names)) if truth.visible[k][action[0], action[1]]]
    assert len(on) == 1, f"pick pixel {tuple(action)} lies on objects {on}"
    return on[0]


def _top(truth, depth, k: int) -> float:
    """Depth (m) of object k's top: the lowest tenth of its visible depths (stray pixels aside)."""
    return float(np.quantile(depth[truth.visible[k]], 0.1))


def _check_rule(policy: str, truth, target: int, depth, picked: int) -> None:
    """The policy's rule (README table), judged on the ground truth before the pick."""
    seen = [k for k in range(len(truth.names)) if truth.visible[k].any()]
    occluders = truth.occlusion.occluders(target)
    if policy == "greedy" and truth.visible[target].any():
        assert picked == target
    elif policy in ("greedy", "height"):
        # The highest object: no other object's top stands more than 1 cm above the picked one's.
        assert _top(truth, depth, picked) <= min(_top(truth, depth, k) for k in seen) + 0.01
    elif policy == "occlusion" and occluders:
        ancestors = truth.occlusion.ancestors(target, max_depth=3)
        free = [k for k in ancestors if not truth.occlusion.occluders(k)]
        assert picked in (free or ancestors) and picked != target
    elif policy == "occlusion":
        assert picked == target
    else:
        assert policy == "random" and picked in seen


@pytest.mark.parametrize("policy", sorted(POLICIES))
def test_every_policy_follows_its_rule_pick_by_pick(policy):
    """Seed 3 (occluded target, 6 objects): every pick, judged on the ground truth before it, obeys
    the policy's rule; the scores and the return add up to the picks made."""
    env = PilePickEnv(difficulty="occluded", **FAST)
    perception, agent = OraclePerception(), make_policy(policy)
    obs, info = env.reset(seed=3)
    agent.reset(3)
    steps, total = 0, 0.0
    for _ in range(env.config.num_objects):
        truth, target = info["ground_truth"], info["target_index"]
        action = agent.act(obs, perception.perceive(obs, info))
        _check_rule(policy, truth, target, obs["depth"][..., 0], _picked_object(truth, action))
        obs, reward, terminated, truncated, info = env.step(action)
        steps, total = steps + 1, total + float(reward)
        assert env.observation_space.contains(obs)
        if terminated or truncated:
            break
    assert terminated or truncated
    scores = info["scores"]
    assert scores["num_picks"] == steps and info["is_success"] == scores["success"] == terminated
    assert total == pytest.approx(env.config.success_reward * scores["success"] - env.config.pick_cost * steps)
    assert scores["unnecessary_picks"] + scores["premature_target_picks"] + scores["failed_picks"] <= steps


def test_arm_episode_with_the_occlusion_policy():
    env = PilePickEnv(robot="arm", num_objects=6, difficulty="occluded")
    perception, agent = OraclePerception(), make_policy("occlusion")
    obs, info = env.reset(seed=2)
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(agent.act(obs, perception.perceive(obs, info)))
        done = terminated or truncated
    assert info["scores"]["success"] and info["scores"]["num_picks"] >= 1
    assert info["scores"]["order_correct"] and info["scores"]["premature_target_picks"] == 0
    assert info["pick"].ik_iterations > 0


def _episode(policy: str, seed: int) -> tuple[dict, bool, bool]:
    """Scores of an oracle episode on an occluded-target pile, and whether the target was visible
    and had occluders at the start."""
    env = PilePickEnv(difficulty="occluded", **FAST)
    perception, agent = OraclePerception(), make_policy(policy)
    obs, info = env.reset(seed=seed)
    agent.reset(seed)
    truth, target = info["ground_truth"], info["target_index"]
    start = (bool(truth.visible[target].any()), bool(truth.occlusion.occluders(target)))
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(agent.act(obs, perception.perceive(obs, info)))
        done = terminated or truncated
    return info["scores"], *start


@pytest.mark.parametrize("seed", [0, 3])
def test_the_occlusion_policy_keeps_the_order_that_greedy_breaks(seed):
    """On these piles the target starts visible but occluded: greedy goes for it at once (a
    premature pick: the order is broken, whether or not it succeeds), the planner removes the
    obstacles first (seed 3: an occluder that is itself occluded, two levels) and keeps the order.

    The order is what is tested, not the transport: on an AMD EPYC (AVX2) the floating cup drops
    seed 0's target on the way to the box (contact physics differs between CPUs in the last bits),
    so ``success`` and with it ``order_correct`` are asserted only where the target arrived."""
    planner, visible, occluded = _episode("occlusion", seed)
    assert visible and occluded
    assert not planner["order_broken"]
    assert planner["order_correct"] == planner["success"]
    assert planner["unnecessary_picks"] == planner["premature_target_picks"] == 0
    assert planner["num_picks"] >= 2  # at least one obstacle, then the target
    greedy, _, _ = _episode("greedy", seed)
    assert greedy["premature_target_picks"] >= 1 and not greedy["order_correct"]


VECTOR_SCRIPT = """
import functools, numpy as np, gymnasium as gym
make = functools.partial(gym.make, "pilepick:PilePick-v0", robot="floating", num_objects=6)
if __name__ == "__main__":
    envs = gym.vector.AsyncVectorEnv([make, make], context="spawn")
    obs, info = envs.reset(seed=[0, 1])
    assert obs["rgb"].shape == (2, 240, 320, 3), obs["rgb"].shape
    obs, rewards, terminated, truncated, info = envs.step(np.array([[120, 160], [120, 160]]))
    assert rewards.shape == (2,) and obs["depth"].shape == (2, 240, 320, 1)
    assert len(info["ground_truth"]) == 2
    envs.close()
    print("vector ok")
"""


def test_async_vector_env_rollout(tmp_path):
    """Two environments in worker processes. Run from a fresh interpreter: worker processes
    started from a process that already holds OpenGL contexts (this test process) can hang."""
    script = tmp_path / "vector.py"
    script.write_text(VECTOR_SCRIPT)
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and "vector ok" in done.stdout, done.stderr[-2000:]


def test_env_config_validation():
    with pytest.raises(UnknownNameError):
        EnvConfig(difficulty="impossible")
    with pytest.raises(InvalidArgumentError):
        EnvConfig(num_objects=0)


def test_objects_folder_and_allow_duplicates_through_gymnasium_make(small_set):
    env = gym.make("PilePick-v0", robot="floating", num_objects=5, objects=str(small_set), allow_duplicates=True,
                   width=160, height=120)
    try:
        obs, info = env.reset(seed=1)
        names = info["ground_truth"].names
        assert set(names) <= {"soup_can", "foam_ball", "iron_block"} and len(names) <= 5
        assert env.observation_space["target"].n == 4
        assert int(obs["target"]) in {1, 2, 3}
    finally:
        env.close()
    with pytest.raises(InvalidArgumentError, match="exceeds the 3 classes"):
        PilePickEnv(robot="floating", num_objects=5, objects=small_set).reset(seed=0)
