"""Geometry of the workspace: the source bin, the obstacle bin, the target box and the cameras.

All positions are in the world frame (metres, z up, floor at z = 0). The layout follows the
paper's picking demo: a bin holding the pile, a bin for obstacles, and a cardboard box for the
target. A robot (added by :mod:`pilepick.robot`) stands at the world origin facing +x.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pilepick.core.errors import InvalidArgumentError


@dataclass(frozen=True)
class Container:
    """An open-topped rectangular container standing on the floor.

    Attributes:
        name: Prefix of the container's geom names in the MuJoCo model.
        center: (x, y) of the container's centre on the floor, metres.
        inner_size: (length along x, width along y) of the interior, metres.
        wall_height: Height of the walls above the floor, metres.
        wall_thickness: Thickness of the walls, metres.
        floor_thickness: Thickness of the floor slab, metres (thick enough that thin objects
            dropped into the container do not tunnel through it in one 5 ms step).
        rgba: Colour of the container.
    """

    name: str
    center: tuple[float, float]
    inner_size: tuple[float, float]
    wall_height: float
    wall_thickness: float = 0.01
    floor_thickness: float = 0.03
    rgba: tuple[float, float, float, float] = (0.2, 0.35, 0.6, 1.0)

    def __post_init__(self) -> None:
        if min(self.inner_size) <= 0 or self.wall_height <= self.floor_thickness:
            raise InvalidArgumentError(
                f"container {self.name!r}: inner_size {self.inner_size} must be positive and "
                f"wall_height {self.wall_height} must exceed floor_thickness {self.floor_thickness}"
            )

    @property
    def floor_z(self) -> float:
        """Height of the top of the container's floor slab, metres."""
        return self.floor_thickness

    def floor_corners(self) -> np.ndarray:
        """(4, 3) world corners (metres) of the interior's floor (the slab's top), in order."""
        (cx, cy), (lx, ly) = self.center, self.inner_size
        signs = ((-1, -1), (1, -1), (1, 1), (-1, 1))
        return np.array([(cx + sx * lx / 2, cy + sy * ly / 2, self.floor_z) for sx, sy in signs])

    def contains(self, point: np.ndarray, margin: float = 0.0) -> bool:
        """Whether a world point (3,) lies inside the interior, shrunk by ``margin`` metres.

        The interior spans the floor slab's top up to ``wall_height + margin`` (an object resting
        on top of the pile may poke out of the bin a little).
        """
        x, y, z = (float(v) for v in point)
        hx, hy = self.inner_size[0] / 2 - margin, self.inner_size[1] / 2 - margin
        return (
            abs(x - self.center[0]) <= hx
            and abs(y - self.center[1]) <= hy
            and self.floor_z - 1e-3 <= z <= self.wall_height + 0.5
        )


@dataclass(frozen=True)
class CameraLayout:
    """A fixed camera given by its position and a point it looks at.

    Attributes:
        name: Camera name in the MuJoCo model.
        position: (x, y, z) world position of the optical centre, metres.
        look_at: (x, y, z) world point on the optical axis, metres.
        up: World direction that appears upwards in the image.
        fovy: Vertical field of view, degrees.
    """

    name: str
    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float]
    fovy: float

    def xyaxes(self) -> tuple[float, ...]:
        """The camera's x (image right) and y (image up) axes in the world, as MJCF ``xyaxes``.

        MuJoCo cameras look along their -z axis.
        """
        forward = np.subtract(self.look_at, self.position).astype(float)
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, self.up)
        if np.linalg.norm(right) < 1e-9:
            raise InvalidArgumentError(f"camera {self.name!r}: up {self.up} is parallel to the view axis")
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        return (*right, *up)


def _default_source_bin() -> Container:
    return Container("source_bin", center=(0.55, 0.0), inner_size=(0.48, 0.36), wall_height=0.15,
                     rgba=(0.22, 0.38, 0.62, 1.0))


def _default_obstacle_bin() -> Container:
    return Container("obstacle_bin", center=(0.35, -0.47), inner_size=(0.40, 0.30), wall_height=0.10,
                     rgba=(0.55, 0.55, 0.58, 1.0))


def _default_target_box() -> Container:
    return Container("target_box", center=(0.35, 0.47), inner_size=(0.36, 0.30), wall_height=0.12,
                     rgba=(0.70, 0.55, 0.36, 1.0))


def _default_top_camera() -> CameraLayout:
    # Straight down over the source bin, image up = +y of the world.
    return CameraLayout("top", position=(0.55, 0.0, 1.0), look_at=(0.55, 0.0, 0.0), up=(0.0, 1.0, 0.0),
                        fovy=36.0)


def _default_oblique_camera() -> CameraLayout:
    return CameraLayout("oblique", position=(1.55, 0.6, 1.2), look_at=(0.3, 0.0, 0.22),
                        up=(0.0, 0.0, 1.0), fovy=50.0)


@dataclass(frozen=True)
class WorkspaceLayout:
    """Everything in the scene that is not an object or the robot."""

    source_bin: Container = field(default_factory=_default_source_bin)
    obstacle_bin: Container = field(default_factory=_default_obstacle_bin)
    target_box: Container = field(default_factory=_default_target_box)
    top_camera: CameraLayout = field(default_factory=_default_top_camera)
    oblique_camera: CameraLayout = field(default_factory=_default_oblique_camera)

    @property
    def containers(self) -> tuple[Container, Container, Container]:
        return (self.source_bin, self.obstacle_bin, self.target_box)
