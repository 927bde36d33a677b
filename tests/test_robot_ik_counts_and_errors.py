"""pilepick.robot.ik: the iteration counts, the start configuration, which error components are
position and tilt, convergence needing both, and the velocity limit on a step too short to reach."""

from __future__ import annotations

import mink
import numpy as np
import pytest

from pilepick.assets.robot import PANDA_VELOCITY_LIMITS, ArmConfig
from pilepick.robot.ik import ArmIK
from pilepick.robot.robots import DOWN

HOME = np.array(ArmConfig().home)


@pytest.fixture(scope="module")
def ik() -> ArmIK:
    return ArmIK()


def _about(axis: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = [k for k in range(3) if k != axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def test_iterations_count_the_qp_solves_of_each_solve() -> None:
    fresh = ArmIK()
    assert fresh.iterations == 0
    far = np.array([2.0, 0.0, 0.3])  # out of reach: every iteration is used
    first = fresh.solve(far, DOWN, q0=HOME, max_iterations=3)
    assert first.iterations == 3 and fresh.iterations == 3 and not first.converged
    second = fresh.solve(far, DOWN, q0=HOME, max_iterations=2)
    assert second.iterations == 2 and fresh.iterations == 5
    fresh.step(far, DOWN, 0.05)
    assert fresh.iterations == 6


def test_no_iteration_leaves_the_start_and_infinite_errors(ik: ArmIK) -> None:
    ik.reset(HOME + 0.2)
    result = ik.solve(np.array([0.5, 0.0, 0.3]), DOWN, q0=HOME, max_iterations=0)
    np.testing.assert_array_equal(result.q, HOME)  # q0 is where it starts
    assert result.iterations == 0 and not result.converged
    assert result.position_error == np.inf and result.orientation_error == np.inf


def test_errors_split_position_and_the_tilt_about_the_tool_axes(ik: ArmIK) -> None:
    """At home, targets 0.1 rad about the tool's own x, then y axis: no position error and a tilt
    of 0.1; about z (yaw, free): no tilt; 3 cm away: a position error of 0.03 and no tilt."""
    position, rotation = ik.tool_pose(HOME)
    for axis, tilt in ((0, 0.1), (1, 0.1), (2, 0.0)):
        ik.frame_task.set_target(mink.SE3.from_rotation_and_translation(
            mink.SO3.from_matrix(rotation @ _about(axis, 0.1)), position))
        pos_err, ori_err = ik.errors()
        assert pos_err == pytest.approx(0.0, abs=1e-9) and ori_err == pytest.approx(tilt, abs=1e-6)
    ik.frame_task.set_target(mink.SE3.from_rotation_and_translation(
        mink.SO3.from_matrix(rotation), position + np.array([0.0, 0.03, 0.0])))
    pos_err, ori_err = ik.errors()
    assert pos_err == pytest.approx(0.03, abs=1e-9) and ori_err == pytest.approx(0.0, abs=1e-9)


def test_convergence_needs_the_position_too(ik: ArmIK) -> None:
    """One 2 ms iteration towards a target 20 cm away with the home orientation: the tilt is
    still within tolerance, the position is not: not converged."""
    position, rotation = ik.tool_pose(HOME)
    result = ik.solve(position + np.array([0.0, 0.2, 0.0]), rotation, q0=HOME, max_iterations=1, dt=0.002)
    assert result.orientation_error < 1e-2 and result.position_error > 0.05 and not result.converged


def test_a_step_too_short_to_reach_moves_at_the_velocity_limit() -> None:
    """2 ms towards a target 20 cm away: without a velocity limit the QP asks for far more than
    Franka's joint speeds; with it, every joint stays within its limit and one is at it. (A fresh
    IK built in the test, so that mutation testing sees the test use the constructor's limits.)"""
    ik = ArmIK()
    position, rotation = ik.tool_pose(HOME)
    ik.reset(HOME)
    dt = 0.002
    q = ik.step(position + np.array([0.0, 0.2, 0.0]), rotation, dt)
    speed = np.abs(q - HOME) / dt
    limits = np.array(PANDA_VELOCITY_LIMITS)
    assert np.all(speed <= limits * (1 + 1e-6) + 1e-9)
    assert np.max(speed / limits) > 0.99
