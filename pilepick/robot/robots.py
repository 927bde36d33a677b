"""The robots that pick, behind one interface: the arm driven by mink IK, and the floating cup.

A robot is commanded once per control tick (``control_dt``) with a tool pose; each tick steps the
physics ``control_dt / timestep`` times. Both robots share the suction physics (MuJoCo's adhesion
actuator on the cup, see :mod:`pilepick.assets.robot`) and report the cup's contacts.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable

import mujoco
import numpy as np

from pilepick.assets.robot import ArmConfig, FloatingCupConfig
from pilepick.core.errors import InvalidArgumentError
from pilepick.robot.ik import ArmIK
from pilepick.sim.scene import Scene

CONTROL_DT = 0.02  # s
DOWN = np.diag([1.0, -1.0, -1.0])  # tool rotation with the suction axis pointing down (world -z)


class SuctionRobot(ABC):
    """A suction cup that can be moved to tool poses (world frame, metres)."""

    def __init__(self, scene: Scene, prefix: str, control_dt: float = CONTROL_DT) -> None:
        self.scene = scene
        model = scene.model
        self.prefix = prefix
        self.control_dt = control_dt
        self.substeps = max(1, int(round(control_dt / model.opt.timestep)))
        self.site_id = model.site(f"{prefix}tool").id
        self.lip_geom = model.geom(f"{prefix}cup/lip").id
        self.suction_actuator = model.actuator(f"{prefix}suction").id
        self.margin = float(model.geom_margin[self.lip_geom])
        self._geom_instance = scene.geom_to_instance()
        self.physics_steps = 0
        self.tick_callbacks: list[Callable[[SuctionRobot], None]] = []  # e.g. a video recorder

    @property
    def sim_time(self) -> float:
        return float(self.scene.data.time)

    def tool_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured (position (3,), rotation (3, 3)) of the tool site in the world."""
        data = self.scene.data
        return data.site_xpos[self.site_id].copy(), data.site_xmat[self.site_id].reshape(3, 3).copy()

    def tick(self) -> None:
        """Advance the physics by one control tick."""
        for _ in range(self.substeps):
            mujoco.mj_step(self.scene.model, self.scene.data)
        self.physics_steps += self.substeps
        for callback in self.tick_callbacks:
            callback(self)

    def set_suction(self, on: bool) -> None:
        self.scene.data.ctrl[self.suction_actuator] = 1.0 if on else 0.0

    @property
    def suction_on(self) -> bool:
        return bool(self.scene.data.ctrl[self.suction_actuator] > 0.5)

    def cup_contacts(self, max_distance: float | None = None) -> list[tuple[int, float]]:
        """(geom id, distance m) of everything the cup's lip touches or nearly touches."""
        max_distance = self.margin if max_distance is None else max_distance
        data = self.scene.data
        out = []
        for c in data.contact[:data.ncon]:
            if c.geom1 == self.lip_geom or c.geom2 == self.lip_geom:
                other = c.geom2 if c.geom1 == self.lip_geom else c.geom1
                if c.dist <= max_distance:
                    out.append((int(other), float(c.dist)))
        return out

    def touched_instances(self, max_distance: float | None = None) -> list[int]:
        """Instances the cup's lip touches, most contacts first.

        Touching means a contact closer than ``max_distance`` (default: the lip's margin, where
        its compliant contact starts to push).
        """
        max_distance = self.margin if max_distance is None else max_distance
        counts: dict[int, int] = {}
        for geom, _ in self.cup_contacts(max_distance):
            inst = int(self._geom_instance[geom])
            if inst >= 0:
                counts[inst] = counts.get(inst, 0) + 1
        return sorted(counts, key=lambda k: -counts[k])

    def touches_workspace(self, max_distance: float | None = None) -> bool:
        """Whether the cup's lip touches something that is not an object (bin, floor)."""
        max_distance = self.margin if max_distance is None else max_distance
        return any(self._geom_instance[g] < 0 for g, _ in self.cup_contacts(max_distance))

    @abstractmethod
    def command(self, position: np.ndarray, rotation: np.ndarray) -> None:
        """Command the tool towards a pose for the next tick (call :meth:`tick` after)."""

    @abstractmethod
    def reachable(self, position: np.ndarray, rotation: np.ndarray) -> bool:
        """Whether the tool can be placed at this pose."""

    @abstractmethod
    def home_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The tool pose at home, out of the top camera's view."""

    @property
    def ik_iterations(self) -> int:
        return 0


class ArmRobot(SuctionRobot):
    """The 7-DoF arm: each tick, one velocity-limited mink IK step gives the joint targets.

    Args:
        scene: A scene built with an :class:`ArmConfig` robot.
    """

    def __init__(self, scene: Scene, control_dt: float = CONTROL_DT) -> None:
        if not isinstance(scene.robot, ArmConfig):
            raise InvalidArgumentError(f"ArmRobot needs a scene built with an ArmConfig robot, got {scene.robot!r}")
        super().__init__(scene, "arm/", control_dt)
        model = scene.model
        self.config: ArmConfig = scene.robot
        self.ik = ArmIK(self.config)
        self.qpos_adr = np.array([model.joint(f"arm/joint{i}").qposadr[0] for i in range(1, 8)])
        self.actuators = np.array([model.actuator(f"arm/act{i}").id for i in range(1, 8)])
        self.limits = model.jnt_range[[model.joint(f"arm/joint{i}").id for i in range(1, 8)]].copy()
        self.q_command = scene.data.qpos[self.qpos_adr].copy()
        self.ik.reset(self.q_command)

    @property
    def q(self) -> np.ndarray:
        """(7,) measured joint angles, rad."""
        return self.scene.data.qpos[self.qpos_adr].copy()

    @property
    def ik_iterations(self) -> int:
        return self.ik.iterations

    def _send(self, q: np.ndarray) -> None:
        self.q_command = np.clip(q, self.limits[:, 0], self.limits[:, 1])
        self.scene.data.ctrl[self.actuators] = self.q_command

    def command(self, position: np.ndarray, rotation: np.ndarray) -> None:
        self.ik.reset(self.q_command)
        self._send(self.ik.step(position, rotation, self.control_dt))

    def command_joints(self, q: np.ndarray) -> None:
        """Command joint angles (rad) directly for the next tick."""
        self._send(np.asarray(q, float))

    def reachable(self, position: np.ndarray, rotation: np.ndarray) -> bool:
        result = self.ik.solve(position, rotation, q0=self.q_command)
        self.ik.reset(self.q_command)
        return result.converged

    def home_pose(self) -> tuple[np.ndarray, np.ndarray]:
        pose = self.ik.tool_pose(np.array(self.config.home))
        self.ik.reset(self.q_command)
        return pose

    def tracking_error(self) -> float:
        """Largest difference between commanded and measured joint angles, rad."""
        return float(np.abs(self.q_command - self.q).max())


class FloatingRobot(SuctionRobot):
    """The floating cup: each tick moves the mocap target; a soft weld pulls the cup along.

    Args:
        scene: A scene built with a :class:`FloatingCupConfig` robot.
        workspace: ((xmin, ymin, zmin), (xmax, ymax, zmax)) where the cup may go, metres.
    """

    def __init__(self, scene: Scene, control_dt: float = CONTROL_DT,
                 workspace: tuple[tuple[float, float, float], tuple[float, float, float]] = ((-0.2, -1.0, 0.0),
                                                                                          (1.2, 1.0, 1.2))) -> None:
        if not isinstance(scene.robot, FloatingCupConfig):
            raise InvalidArgumentError(
                f"FloatingRobot needs a scene built with a FloatingCupConfig robot, got {scene.robot!r}")
        super().__init__(scene, "float/", control_dt)
        self.config: FloatingCupConfig = scene.robot
        self.mocap = int(scene.model.body_mocapid[scene.model.body("float/target").id])
        self.length = self.config.suction.length
        self.workspace = (np.array(workspace[0]), np.array(workspace[1]))

    def command(self, position: np.ndarray, rotation: np.ndarray) -> None:
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.asarray(rotation, float).ravel())
        self.scene.data.mocap_pos[self.mocap] = position - rotation[:, 2] * self.length
        self.scene.data.mocap_quat[self.mocap] = quat

    def reachable(self, position: np.ndarray, rotation: np.ndarray) -> bool:
        return bool(np.all(position >= self.workspace[0]) and np.all(position <= self.workspace[1]))

    def home_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array(self.config.home, float), DOWN.copy()


def make_robot(scene: Scene, control_dt: float = CONTROL_DT) -> SuctionRobot:
    """The robot driver matching the robot the scene was built with."""
    if isinstance(scene.robot, ArmConfig):
        return ArmRobot(scene, control_dt)
    if isinstance(scene.robot, FloatingCupConfig):
        return FloatingRobot(scene, control_dt)
    raise InvalidArgumentError("the scene has no robot: build it with robot=ArmConfig() or FloatingCupConfig()")
