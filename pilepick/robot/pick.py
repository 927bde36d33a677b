"""The pick-and-place primitive: from a pixel of the top camera to an object in a container.

Sequence: back-project the pixel with the depth image and the camera model, estimate the surface
normal from depth, approach along the normal, descend until the cup touches, switch suction on,
lift, carry to the destination (obstacle bin or target box), lower, release, rise straight up,
and go home (out of the camera's view). Failures are results (:class:`PickResult.failure`), not
exceptions; only an invalid pixel raises.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, fields
from enum import Enum

import mujoco
import numpy as np

from pilepick.core.image_size import at_width
from pilepick.core.errors import InvalidArgumentError
from pilepick.robot.motion import go_home, move_linear
from pilepick.robot.robots import FloatingRobot, SuctionRobot
from pilepick.sim.camera import CameraModel
from pilepick.sim.layout import Container


class Failure(str, Enum):
    """Why a pick failed."""

    UNREACHABLE = "unreachable"  # the approach or grasp pose is outside the robot's reach
    IK_FAILED = "ik_failed"  # the tool did not follow its path (IK did not converge)
    NO_CONTACT = "no_contact"  # the cup reached no object (empty space or the bin)
    NOT_LIFTED = "not_lifted"  # suction did not hold the object (too heavy, buried, bad seal)
    DROPPED = "dropped"  # the object fell off the cup on the way


@dataclass(frozen=True)
class PickConfig:
    """Speeds (m/s), distances (m) and waits (s) of the pick primitive."""

    approach_distance: float = 0.08
    transit_speed: float = 0.8
    carry_speed: float = 0.4  # while an object hangs on the cup: faster swings it off (measured in the README)
    descend_speed: float = 0.12
    lift_speed: float = 0.5
    max_overshoot: float = 0.04  # how far past the surface point the cup may descend
    press_depth: float = 0.006  # pressing on after first touch, for a seal
    suction_wait: float = 0.1
    carry_clearance: float = 0.12  # above the highest wall, for the object's lower end
    held_reach: float = 0.15  # how far a held object may hang below the cup while it is carried
    release_clearance: float = 0.03  # lowest end of the held object above the destination's floor
    release_wait: float = 0.3
    # Straight up after letting go, at least to the carry height; None: straight home (as before December 20).
    retreat_distance: float | None = 0.05
    settle_wait: float = 0.3
    max_tilt_deg: float = 30.0  # approach directions tilted more than this from vertical are clamped
    # Pixels either side for the normal estimate, at the default 320-pixel-wide camera; a camera
    # of another width scales it (normal_window_for), so the patch keeps its size on the object.
    normal_window: int = 5

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None and f.name == "retreat_distance":
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InvalidArgumentError(f"PickConfig.{f.name} {value!r} must be a finite number")
            if f.name.endswith("_speed") and value <= 0:
                raise InvalidArgumentError(f"PickConfig.{f.name} {value!r} must be > 0 (m/s)")
            if value < 0:
                raise InvalidArgumentError(f"PickConfig.{f.name} {value!r} must be >= 0")
        if not 0 <= self.max_tilt_deg < 90:
            raise InvalidArgumentError(f"PickConfig.max_tilt_deg {self.max_tilt_deg!r} must be in [0, 90)")
        if self.normal_window != int(self.normal_window) or self.normal_window < 1:
            raise InvalidArgumentError(f"PickConfig.normal_window {self.normal_window!r} must be an integer >= 1")


# The floating cup has no arm dynamics to respect: it moves faster and waits less.
FLOATING_PICK = PickConfig(transit_speed=1.0, carry_speed=1.0, descend_speed=0.3, lift_speed=0.8,
                           suction_wait=0.04, release_wait=0.16, settle_wait=0.1)


def default_pick_config(robot: SuctionRobot) -> PickConfig:
    """:class:`PickConfig` defaults for the arm, :data:`FLOATING_PICK` for the floating cup."""
    return FLOATING_PICK if isinstance(robot, FloatingRobot) else PickConfig()


@dataclass
class PickResult:
    """What a pick did. Failures are reported here, never raised.

    Attributes:
        success: The lifted object ended in the destination.
        picked: Instance index of the lifted object, or None.
        picked_name: Its class name.
        destination: Container the object was meant for ("" when nothing was lifted and the
            destination depended on the lifted object, through ``overrides``).
        placed_in: Container it ended in (``source_bin``, ``obstacle_bin``, ``target_box``), ``floor``,
            or None when nothing was lifted.
        dragged: Other instances that left the source bin during the pick.
        failure: A :class:`Failure` value, or None.
        pixel: (row, col) picked.
        point: (3,) world point at the pixel, m.
        normal: (3,) estimated surface normal, world frame.
        sim_time: Simulated time of the pick, s.
        wall_time: Wall-clock time, s.
        ik_iterations: mink QP solves (0 for the floating cup).
        physics_steps: mj_step calls.
    """

    success: bool
    picked: int | None
    picked_name: str | None
    destination: str
    placed_in: str | None
    dragged: list[int]
    failure: str | None
    pixel: tuple[int, int]
    point: list[float]
    normal: list[float]
    sim_time: float = 0.0
    wall_time: float = field(default=0.0, compare=False)  # differs between runs: not part of equality
    ik_iterations: int = 0
    physics_steps: int = 0
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return asdict(self)


def normal_window_for(config: PickConfig, camera: CameraModel) -> int:
    """``config.normal_window`` (chosen for the 320-pixel-wide default camera) in pixels of
    ``camera``: scaled with its width, rounded, at least 1."""
    return at_width(config.normal_window, camera.width)


def surface_at_pixel(depth: np.ndarray, camera: CameraModel, row: int, col: int,
                     window: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """World point and unit surface normal (pointing towards the camera) at a pixel.

    The normal is the least-squares plane normal of the back-projected points in a
    ``(2 window + 1)^2`` neighbourhood whose depth is within 2 cm of the centre's.
    """
    row, col = camera.check_pixel(row, col)
    if depth.shape != (camera.height, camera.width):
        raise InvalidArgumentError(f"depth shape {depth.shape} != camera size {(camera.height, camera.width)}")
    d = float(depth[row, col])
    if not np.isfinite(d) or d <= 0:
        raise InvalidArgumentError(f"no depth at pixel ({row}, {col}): {d}")
    point = camera.pixel_to_world(row, col, d)
    r0, r1 = max(row - window, 0), min(row + window + 1, camera.height)
    c0, c1 = max(col - window, 0), min(col + window + 1, camera.width)
    rows, cols = np.mgrid[r0:r1, c0:c1]
    patch = depth[r0:r1, c0:c1]
    keep = np.isfinite(patch) & (np.abs(patch - d) < 0.02)
    pts = np.array([camera.pixel_to_world(r, c, z) for r, c, z in zip(rows[keep], cols[keep], patch[keep])])
    to_camera = camera.position - point
    if len(pts) < 3:
        return point, to_camera / np.linalg.norm(to_camera)
    _, _, vt = np.linalg.svd(pts - pts.mean(axis=0), full_matrices=False)
    normal = vt[-1]
    if np.dot(normal, to_camera) < 0:
        normal = -normal
    return point, normal / np.linalg.norm(normal)


def approach_rotation(normal: np.ndarray, max_tilt_deg: float, reference_x: np.ndarray | None = None) -> np.ndarray:
    """Tool rotation whose z axis (the suction axis) points into the surface, tilted at most ``max_tilt_deg``.

    The yaw about the suction axis is free for the task; it is chosen closest to ``reference_x``
    (the current tool x axis) so that moves do not spin the cup needlessly.
    """
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    up = np.array([0.0, 0.0, 1.0])
    tilt = np.arccos(np.clip(np.dot(n, up), -1.0, 1.0))
    limit = np.deg2rad(max_tilt_deg)
    if tilt > limit:
        horizontal = n - np.dot(n, up) * up
        horizontal /= np.linalg.norm(horizontal)
        n = np.cos(limit) * up + np.sin(limit) * horizontal
    z = -n
    for ref in (reference_x, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        if ref is None:
            continue
        x = np.asarray(ref, float) - np.dot(ref, z) * z
        if np.linalg.norm(x) > 1e-3:
            break
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _where(robot: SuctionRobot, index: int) -> str:
    """Container holding instance ``index``'s centre of mass, or ``floor``."""
    com = robot.scene.data.xipos[robot.scene.instances[index].body_id]
    for box in robot.scene.layout.containers:
        if box.contains(com):
            return box.name
    return "floor"


def _wait(robot: SuctionRobot, seconds: float) -> None:
    position, rotation = robot.tool_pose()
    for _ in range(max(1, int(round(seconds / robot.control_dt)))):
        robot.command(position, rotation)
        robot.tick()


def pick(robot: SuctionRobot, pixel: tuple[int, int], depth: np.ndarray, camera: CameraModel,
         destination: str = "obstacle_bin", config: PickConfig | None = None, *,
         overrides: Mapping[int, str] | None = None) -> PickResult:
    """Pick whatever is at ``pixel`` of the top camera and place it in ``destination``.

    Args:
        robot: The robot in the scene the depth image shows.
        pixel: (row, col) of the top camera image.
        depth: (H, W) float32 depth, metres, from ``camera``.
        camera: The camera model of the depth image.
        destination: ``obstacle_bin`` or ``target_box`` (any container name of the layout but the
            source bin): where the lifted object goes.
        config: Speeds and distances (default: :func:`default_pick_config`).
        overrides: Instance index -> container name, for the instances that go elsewhere than
            ``destination`` once lifted (e.g. ``{target: "target_box"}``).

    Raises:
        InvalidArgumentError: The pixel is outside the image, not integer, NaN, or has no depth;
            a destination is unknown.
    """
    config = config or default_pick_config(robot)
    t0, sim0, steps0, ik0 = time.perf_counter(), robot.sim_time, robot.physics_steps, robot.ik_iterations
    containers: dict[str, Container] = {c.name: c for c in robot.scene.layout.containers
                                        if c.name != robot.scene.layout.source_bin.name}
    overrides = dict(overrides or {})
    for name in (destination, *overrides.values()):
        _check_destination(name, containers)
    row, col = camera.check_pixel(*pixel)
    point, normal = surface_at_pixel(depth, camera, row, col, normal_window_for(config, camera))
    before = set(robot.scene.in_source_bin())
    result = PickResult(success=False, picked=None, picked_name=None, destination="" if overrides else destination,
                        placed_in=None, dragged=[], failure=None, pixel=(row, col), point=point.tolist(),
                        normal=normal.tolist())

    def container_for(index: int) -> Container:
        return containers[overrides.get(index, destination)]

    failure, picked = _execute(robot, point, normal, container_for, config)
    if picked is not None:
        result.picked, result.picked_name = picked, robot.scene.instances[picked].name
        result.destination = overrides.get(picked, destination)
    mujoco.mj_forward(robot.scene.model, robot.scene.data)
    if result.picked is not None:
        result.placed_in = _where(robot, result.picked)
        if failure is None and result.placed_in != result.destination:
            failure = Failure.DROPPED.value
    result.failure = failure
    result.success = failure is None and result.placed_in == result.destination
    result.dragged = sorted(before - set(robot.scene.in_source_bin()) - {result.picked})
    result.sim_time = robot.sim_time - sim0
    result.wall_time = time.perf_counter() - t0
    result.physics_steps = robot.physics_steps - steps0
    result.ik_iterations = robot.ik_iterations - ik0
    return result


def _check_destination(name: str, containers: dict[str, Container]) -> str:
    if name not in containers:
        raise InvalidArgumentError(f"destination {name!r} must be one of {sorted(containers)}")
    return name


def _execute(robot: SuctionRobot, point: np.ndarray, normal: np.ndarray,
             container_for: Callable[[int], Container], config: PickConfig) -> tuple[str | None, int | None]:
    """Run the motion sequence. Always ends at home, suction off.

    Returns:
        (failure, picked): a :class:`Failure` value or None, and the index of the instance that
        was lifted (carried to ``container_for(index)``), or None when nothing was lifted.
    """
    rotation = approach_rotation(normal, config.max_tilt_deg, reference_x=robot.tool_pose()[1][:, 0])
    axis = rotation[:, 2]  # into the surface
    above = point - axis * config.approach_distance
    bottom = point + axis * config.max_overshoot
    if not (robot.reachable(above, rotation) and robot.reachable(point, rotation)):
        go_home(robot, config.transit_speed)
        return Failure.UNREACHABLE.value, None
    walls = max(c.wall_height for c in robot.scene.layout.containers)
    transit_z = walls + config.carry_clearance + config.held_reach
    start, _ = robot.tool_pose()
    waypoints = [np.array([start[0], start[1], max(start[2], transit_z)]),
                 np.array([above[0], above[1], max(above[2], transit_z)]), above]
    for waypoint in waypoints:
        if waypoint is not above and not robot.reachable(waypoint, rotation):
            continue  # a transit waypoint out of reach: go straight on to the next one
        if not move_linear(robot, waypoint, rotation, config.transit_speed).arrived:
            go_home(robot, config.transit_speed)
            return Failure.IK_FAILED.value, None
    move_linear(robot, bottom, rotation, config.descend_speed,
                stop=lambda: bool(robot.touched_instances() or robot.touches_workspace()))
    touched = robot.touched_instances()
    if not touched:
        go_home(robot, config.transit_speed)
        return Failure.NO_CONTACT.value, None
    robot.set_suction(True)
    here, _ = robot.tool_pose()
    move_linear(robot, here + axis * config.press_depth, rotation, config.descend_speed, settle=False)
    _wait(robot, config.suction_wait)
    lift_z = transit_z
    here, _ = robot.tool_pose()
    move_linear(robot, [here[0], here[1], lift_z], rotation, config.lift_speed)
    held = robot.touched_instances(max_distance=robot.margin)
    if not held:
        robot.set_suction(False)
        go_home(robot, config.transit_speed)
        return Failure.NOT_LIFTED.value, None
    picked = held[0]
    box = container_for(picked)
    drop = np.array([box.center[0], box.center[1], lift_z])
    move_linear(robot, drop, rotation, config.carry_speed,
                stop=lambda: picked not in robot.touched_instances(max_distance=robot.margin))
    if picked in robot.touched_instances(max_distance=robot.margin):
        reach = max(robot.scene.instances[picked].model.size)  # how far it can hang below the cup
        move_linear(robot, [drop[0], drop[1], box.floor_z + reach + config.release_clearance], rotation,
                    config.lift_speed)
    robot.set_suction(False)
    _wait(robot, config.release_wait)
    # Rise clear of what was let go before the arm swings home: an object leaning on the cup's
    # side was dragged out of the destination by the swing.
    if config.retreat_distance is not None:
        here, _ = robot.tool_pose()
        move_linear(robot, [here[0], here[1], max(lift_z, here[2] + config.retreat_distance)], rotation,
                    config.lift_speed)
    go_home(robot, config.transit_speed)
    _wait(robot, config.settle_wait)
    return None, picked
