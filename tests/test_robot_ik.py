from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pilepick.assets.robot import (PANDA_DH, PANDA_FLANGE_D, PANDA_JOINT_LIMITS, ArmConfig, arm_only_spec)
from pilepick.robot.ik import ArmIK
from pilepick.robot.robots import DOWN


def _dh_flange(q: np.ndarray) -> np.ndarray:
    """Flange position from Franka's modified DH table, by hand."""
    T = np.eye(4)
    for link, theta in zip(PANDA_DH, q):
        ca, sa, ct, st = np.cos(link.alpha), np.sin(link.alpha), np.cos(theta), np.sin(theta)
        T = T @ np.array([[ct, -st, 0, link.a],
                          [st * ca, ct * ca, -sa, -sa * link.d],
                          [st * sa, ct * sa, ca, ca * link.d],
                          [0, 0, 0, 1]])
    return (T @ np.array([0, 0, PANDA_FLANGE_D, 1.0]))[:3]


def test_arm_kinematics_match_the_panda_dh_table():
    model = arm_only_spec().compile()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = np.array([rng.uniform(lo, hi) for lo, hi in PANDA_JOINT_LIMITS])
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(data.xpos[model.body("arm/flange").id], _dh_flange(q), atol=1e-9)


def test_joint_limits_are_franka_limits_in_radians():
    model = arm_only_spec().compile()
    np.testing.assert_allclose(model.jnt_range, np.array(PANDA_JOINT_LIMITS))


@pytest.fixture(scope="module")
def ik() -> ArmIK:
    return ArmIK()


def test_random_reachable_poses_are_reached(ik):
    """Poses of random joint configurations around the workspace are reached from home."""
    rng = np.random.default_rng(1)
    home = np.array(ArmConfig().home)
    limits = np.array(PANDA_JOINT_LIMITS)
    for _ in range(20):
        q = np.clip(home + rng.uniform(-0.6, 0.6, size=7), limits[:, 0] + 0.05, limits[:, 1] - 0.05)
        target, rotation = ik.tool_pose(q)
        result = ik.solve(target, rotation, q0=home)
        assert result.converged, (target, result)
        position, achieved = ik.tool_pose(result.q)
        assert np.linalg.norm(position - target) <= 2e-3
        axis_error = np.arccos(np.clip(achieved[:, 2] @ rotation[:, 2], -1, 1))
        assert axis_error <= 0.02
        assert np.all(result.q >= limits[:, 0] - 1e-6) and np.all(result.q <= limits[:, 1] + 1e-6)


def test_an_unreachable_pose_does_not_converge(ik):
    result = ik.solve(np.array([2.0, 0.0, 0.3]), DOWN, q0=np.array(ArmConfig().home))
    assert not result.converged and result.position_error > 0.5


def _yawed(rotation: np.ndarray, angle: float) -> np.ndarray:
    """``rotation`` turned by ``angle`` rad about its own z (the suction axis)."""
    c, s = np.cos(angle), np.sin(angle)
    return rotation @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_yaw_about_the_suction_axis_is_free(ik):
    """A target turned 1 rad about the suction axis is reached without turning the tool: the
    tool's x axis stays where it was, not where the target's is."""
    home = np.array(ArmConfig().home)
    position, rotation = ik.tool_pose(home)
    result = ik.solve(position, _yawed(rotation, 1.0), q0=home)
    assert result.converged and result.position_error <= 1e-3 and result.orientation_error <= 1e-2
    _, achieved = ik.tool_pose(result.q)
    turned = np.arccos(np.clip(achieved[:, 0] @ rotation[:, 0], -1, 1))
    assert turned < 0.2  # a yaw cost would have turned it by about 1 rad
    assert np.abs(result.q - home).max() < 0.1


def test_a_tilted_target_is_reached_within_a_hundredth_of_a_radian(ik):
    """Same position, suction axis tilted by 0.3 rad: converging needs the tilt, not only the position."""
    home = np.array(ArmConfig().home)
    position, rotation = ik.tool_pose(home)
    c, s = np.cos(0.3), np.sin(0.3)
    tilted = rotation @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    result = ik.solve(position, tilted, q0=home)
    assert result.converged and result.orientation_error <= 1e-2 and result.position_error <= 1e-3
    _, achieved = ik.tool_pose(result.q)
    assert np.arccos(np.clip(achieved[:, 2] @ tilted[:, 2], -1, 1)) <= 0.011


def test_one_step_keeps_within_the_panda_velocity_limits(ik):
    from pilepick.assets.robot import PANDA_VELOCITY_LIMITS
    home = np.array(ArmConfig().home)
    position, rotation = ik.tool_pose(home)
    ik.reset(home)
    dt = 0.05
    q = ik.step(position + np.array([0.25, -0.25, -0.2]), rotation, dt)
    speed = np.abs(q - home) / dt
    assert np.all(speed <= np.array(PANDA_VELOCITY_LIMITS) * (1 + 1e-6) + 1e-9)
    assert speed.max() > 0.5 * min(PANDA_VELOCITY_LIMITS)  # it did move, at the limit
