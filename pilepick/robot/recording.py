"""Record a robot's motion as video frames from a camera of the scene, written as a GIF."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np

from pilepick.core.io import atomic_write_bytes
from pilepick.robot.robots import SuctionRobot
from pilepick.sim.render import SceneRenderer


class FrameRecorder:
    """Collects a frame every ``every`` control ticks while attached to a robot.

    Args:
        renderer: Renderer of the robot's scene.
        camera: Camera to film from.
        every: Ticks between frames.
    """

    def __init__(self, renderer: SceneRenderer, camera: str = "oblique", every: int = 5) -> None:
        self.renderer, self.camera, self.every = renderer, camera, every
        self.frames: list[np.ndarray] = []
        self._ticks = 0

    def __call__(self, robot: SuctionRobot) -> None:
        self._ticks += 1
        if self._ticks % self.every == 0:
            self.capture()

    def capture(self) -> None:
        """Add a frame now."""
        self.frames.append(self.renderer.rgb(self.camera))

    def attach(self, robot: SuctionRobot) -> None:
        robot.tick_callbacks.append(self)

    def detach(self, robot: SuctionRobot) -> None:
        robot.tick_callbacks.remove(self)


def write_gif(path: Path | str, frames: list[np.ndarray], fps: float = 10.0) -> None:
    """Write (H, W, 3) uint8 frames as a looping GIF, atomically (temporary file, then rename)."""
    data = iio.imwrite("<bytes>", np.stack(frames), extension=".gif", duration=1000.0 / fps, loop=0)
    atomic_write_bytes(Path(path), data)
