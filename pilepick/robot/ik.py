"""Inverse kinematics of the arm with mink, on an arm-only model.

Tasks: a FrameTask on the tool site whose orientation cost leaves the yaw about the suction axis
free, and a low-cost PostureTask pulling towards the home pose. Limits: ConfigurationLimit and
VelocityLimit (Franka's joint velocity limits). Solver: daqp. Solving on a model that holds only
the arm keeps the objects' free joints out of the QP.
"""

from __future__ import annotations

from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from pilepick.assets.robot import PANDA_VELOCITY_LIMITS, ArmConfig, arm_only_spec

POSITION_TOL = 1e-3  # m
ORIENTATION_TOL = 1e-2  # rad, about the tool's x and y axes (yaw about z is free)


@dataclass(frozen=True)
class IKResult:
    """Outcome of a static IK solve.

    Attributes:
        q: (7,) joint angles, rad.
        converged: Whether the tool reached the target within tolerance.
        iterations: QP solves used.
        position_error: Remaining tool position error, m.
        orientation_error: Remaining tilt error of the suction axis, rad.
    """

    q: np.ndarray
    converged: bool
    iterations: int
    position_error: float
    orientation_error: float


def _se3(position: np.ndarray, rotation: np.ndarray) -> mink.SE3:
    return mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(np.asarray(rotation, float)),
                                                  np.asarray(position, float))


class ArmIK:
    """Differential and static IK for the tool site of the arm.

    Args:
        config: The arm (its home pose is the posture target).
        posture_cost: Cost of the PostureTask (small: it only resolves redundancy).
        damping: Levenberg-Marquardt damping of the QP.
    """

    def __init__(self, config: ArmConfig | None = None, posture_cost: float = 1e-3, damping: float = 1e-3,
                 prefix: str = "arm/") -> None:
        self.config = config or ArmConfig()
        self.model = arm_only_spec(self.config, prefix).compile()
        self.configuration = mink.Configuration(self.model)
        self.site = f"{prefix}tool"
        self.frame_task = mink.FrameTask(self.site, "site", position_cost=1.0, orientation_cost=[1.0, 1.0, 0.0],
                                         lm_damping=1.0)
        self.posture_task = mink.PostureTask(self.model, cost=posture_cost)
        self.posture_task.set_target(np.array(self.config.home))
        velocities = {f"{prefix}joint{i}": v for i, v in enumerate(PANDA_VELOCITY_LIMITS, start=1)}
        self.limits = [mink.ConfigurationLimit(self.model), mink.VelocityLimit(self.model, velocities)]
        self.damping = damping
        self.iterations = 0  # QP solves since construction

    @property
    def q(self) -> np.ndarray:
        return self.configuration.q.copy()

    def reset(self, q: np.ndarray) -> None:
        """Set the IK's joint configuration (rad)."""
        self.configuration.update(np.asarray(q, float))

    def tool_pose(self, q: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), rotation (3, 3)) of the tool site at ``q`` (default: the current q)."""
        if q is not None:
            self.reset(q)
        T = self.configuration.get_transform_frame_to_world(self.site, "site")
        return T.translation(), T.rotation().as_matrix()

    def errors(self) -> tuple[float, float]:
        """(position error m, suction-axis tilt error rad) of the current q to the target."""
        err = self.frame_task.compute_error(self.configuration)
        return float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:5]))

    def step(self, position: np.ndarray, rotation: np.ndarray, dt: float) -> np.ndarray:
        """One velocity-limited IK step of ``dt`` seconds towards a tool pose; returns the new q."""
        self.frame_task.set_target(_se3(position, rotation))
        v = mink.solve_ik(self.configuration, [self.frame_task, self.posture_task], dt, "daqp",
                          damping=self.damping, limits=self.limits)
        self.configuration.integrate_inplace(v, dt)
        self.iterations += 1
        return self.configuration.q.copy()

    def solve(self, position: np.ndarray, rotation: np.ndarray, q0: np.ndarray | None = None,
              max_iterations: int = 200, dt: float = 0.05) -> IKResult:
        """Static IK: iterate :meth:`step` from ``q0`` until the tool pose is reached."""
        if q0 is not None:
            self.reset(q0)
        start = self.iterations
        pos_err = ori_err = np.inf
        for _ in range(max_iterations):
            self.step(position, rotation, dt)
            pos_err, ori_err = self.errors()
            if pos_err <= POSITION_TOL and ori_err <= ORIENTATION_TOL:
                break
        return IKResult(q=self.q, converged=bool(pos_err <= POSITION_TOL and ori_err <= ORIENTATION_TOL),
                        iterations=self.iterations - start, position_error=pos_err, orientation_error=ori_err)


def joint_limits(model: mujoco.MjModel) -> np.ndarray:
    """(nq, 2) joint ranges of an arm-only model, rad."""
    return model.jnt_range.copy()
