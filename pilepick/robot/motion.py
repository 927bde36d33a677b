"""Smooth motions of a :class:`~pilepick.robot.robots.SuctionRobot`: straight tool lines and going home.

Straight lines interpolate the tool position linearly and its orientation by slerp, timed by a
quintic (minimum-jerk) profile, so velocity and acceleration start and end at zero.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from pilepick.assets.robot import PANDA_VELOCITY_LIMITS
from pilepick.robot.robots import ArmRobot, SuctionRobot

SETTLE_TOL = 0.004  # m: a move has arrived when the tool is this close to its goal
MAX_SETTLE_TIME = 0.6  # s of extra ticks to let the tool catch up after a trajectory


@dataclass(frozen=True)
class MoveOutcome:
    """How a motion ended.

    Attributes:
        arrived: The tool ended within ``SETTLE_TOL`` of the goal.
        stopped: The ``stop`` condition ended the motion early.
        error: Final tool position error, m.
    """

    arrived: bool
    stopped: bool
    error: float


def min_jerk(s: float) -> float:
    """Quintic time scaling of s in [0, 1]: 10 s^3 - 15 s^4 + 6 s^5."""
    return s * s * s * (10 - 15 * s + 6 * s * s)


def _quat(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(rotation, float).ravel())
    return q


def _rotation(quat: np.ndarray) -> np.ndarray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat / np.linalg.norm(quat))
    return mat.reshape(3, 3)


def slerp(q0: np.ndarray, q1: np.ndarray, t: float) -> np.ndarray:
    """Spherical interpolation between unit quaternions, shortest way."""
    dot = float(np.dot(q0, q1))
    if dot < 0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + t * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = np.arccos(dot)
    return (np.sin((1 - t) * theta) * q0 + np.sin(t * theta) * q1) / np.sin(theta)


def move_linear(robot: SuctionRobot, position: np.ndarray, rotation: np.ndarray, speed: float,
                stop: Callable[[], bool] | None = None, settle: bool = True) -> MoveOutcome:
    """Move the tool along a straight line to a pose at about ``speed`` m/s (peak 1.9x that).

    Args:
        stop: Checked after every tick; the motion ends early when it returns True.
        settle: Keep commanding the goal for up to ``MAX_SETTLE_TIME`` until the tool arrives.
    """
    start_pos, start_rot = robot.tool_pose()
    position = np.asarray(position, float)
    q0, q1 = _quat(start_rot), _quat(rotation)
    angle = 2 * np.arccos(min(1.0, abs(float(np.dot(q0, q1)))))
    duration = max(np.linalg.norm(position - start_pos) / speed, angle / 2.0, 2 * robot.control_dt)
    ticks = int(np.ceil(duration / robot.control_dt))
    for k in range(1, ticks + 1):
        s = min_jerk(k / ticks)
        robot.command(start_pos + s * (position - start_pos), _rotation(slerp(q0, q1, s)))
        robot.tick()
        if stop is not None and stop():
            return MoveOutcome(False, True, float(np.linalg.norm(robot.tool_pose()[0] - position)))
    return _settle(robot, position, rotation, stop) if settle else MoveOutcome(
        False, False, float(np.linalg.norm(robot.tool_pose()[0] - position)))


def _settle(robot: SuctionRobot, position: np.ndarray, rotation: np.ndarray,
            stop: Callable[[], bool] | None) -> MoveOutcome:
    error = float(np.linalg.norm(robot.tool_pose()[0] - position))
    for _ in range(int(MAX_SETTLE_TIME / robot.control_dt)):
        if error <= SETTLE_TOL:
            break
        robot.command(position, rotation)
        robot.tick()
        if stop is not None and stop():
            return MoveOutcome(False, True, error)
        error = float(np.linalg.norm(robot.tool_pose()[0] - position))
    return MoveOutcome(error <= SETTLE_TOL, False, error)


def move_joints(robot: ArmRobot, q: np.ndarray, speed_fraction: float = 0.8) -> MoveOutcome:
    """Move the arm in joint space to ``q`` (rad) with a min-jerk profile at a fraction of its velocity limits."""
    start = robot.q_command.copy()
    q = np.asarray(q, float)
    vmax = np.array(PANDA_VELOCITY_LIMITS) * speed_fraction
    duration = max(float((1.875 * np.abs(q - start) / vmax).max()), 2 * robot.control_dt)  # 1.875: min-jerk peak
    ticks = int(np.ceil(duration / robot.control_dt))
    for k in range(1, ticks + 1):
        robot.command_joints(start + min_jerk(k / ticks) * (q - start))
        robot.tick()
    for _ in range(int(MAX_SETTLE_TIME / robot.control_dt)):
        if robot.tracking_error() < 0.01:
            break
        robot.tick()
    robot.ik.reset(robot.q_command)
    return MoveOutcome(robot.tracking_error() < 0.01, False, robot.tracking_error())


def go_home(robot: SuctionRobot, speed: float = 1.0) -> MoveOutcome:
    """Move the robot to its home pose, out of the top camera's view."""
    if isinstance(robot, ArmRobot):
        return move_joints(robot, np.array(robot.config.home))
    position, rotation = robot.home_pose()
    return move_linear(robot, position, rotation, speed)
