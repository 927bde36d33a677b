"""Headless rendering of a :class:`~pilepick.sim.scene.Scene`: RGB, depth, instance ids, amodal masks.

One ``mujoco.Renderer`` (one OpenGL context) is kept per :class:`SceneRenderer` and reused for
every image kind. Rendering is headless through ``MUJOCO_GL`` (``egl`` by default, set by
``import pilepick``).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

from pilepick.core.image_size import DEFAULT_SIZE
from pilepick.core.errors import InvalidArgumentError, RenderContextError
from pilepick.sim.camera import CameraModel
from pilepick.sim.scene import OBJECT_VISUAL_GROUP, SOLO_GROUP, Scene


_GL_PID: int | None = None  # the process that made this module's first OpenGL context


def _check_own_gl_process() -> None:
    """Fail at once, instead of hanging, in a process forked from one that had rendered.

    Mesa's llvmpipe renders with threads that a forked child does not have: its first render
    waits for them for ever (e.g. ``gymnasium.vector.AsyncVectorEnv`` with the default ``fork``
    start method after the parent rendered). ``LP_NUM_THREADS=0`` (set before the first render)
    makes llvmpipe render in the calling thread, which survives a fork.
    """
    global _GL_PID
    pid = os.getpid()
    if _GL_PID is not None and _GL_PID != pid and os.environ.get("LP_NUM_THREADS") != "0":
        raise RenderContextError(
            f"process {pid} was forked from process {_GL_PID}, which had rendered: OpenGL cannot render in a "
            "forked copy of it (it would hang). Start workers with 'spawn' or 'forkserver', e.g. "
            "gymnasium.vector.AsyncVectorEnv(fns, context='spawn'), or set LP_NUM_THREADS=0 before the first render")
    _GL_PID = pid


class SceneRenderer:
    """Renders images of one scene at one resolution.

    Args:
        scene: The scene to render (its model must not change for this renderer's lifetime).
        width: Image width, pixels (at most the model's ``visual.global.offwidth``).
        height: Image height, pixels (at most ``offheight``).
    """

    def __init__(self, scene: Scene, width: int = DEFAULT_SIZE[0], height: int = DEFAULT_SIZE[1]) -> None:
        model = scene.model
        if not (0 < width <= model.vis.global_.offwidth and 0 < height <= model.vis.global_.offheight):
            raise InvalidArgumentError(
                f"render size {width}x{height} must be within 1x1..{model.vis.global_.offwidth}x"
                f"{model.vis.global_.offheight} (the model's offscreen buffer)"
            )
        self.scene = scene
        self.width, self.height = width, height
        _check_own_gl_process()
        self._renderer = mujoco.Renderer(model, height=height, width=width)
        self._option = mujoco.MjvOption()
        self._solo_option = mujoco.MjvOption()
        self._solo_option.geomgroup[:] = 0
        self._solo_option.geomgroup[SOLO_GROUP] = 1
        self._geom_to_instance = scene.geom_to_instance()

    def close(self) -> None:
        """Free the OpenGL context."""
        self._renderer.close()

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def camera(self, name: str = "top") -> CameraModel:
        """The pinhole model of camera ``name`` at this renderer's resolution."""
        return CameraModel.from_mujoco(self.scene.model, self.scene.data, name, self.width, self.height)

    def rgb(self, camera: str = "top") -> np.ndarray:
        """(H, W, 3) uint8 colour image."""
        self._renderer.update_scene(self.scene.data, camera, self._option)
        return self._renderer.render().copy()

    def depth(self, camera: str = "top") -> np.ndarray:
        """(H, W) float32 depth, metres along the optical axis (camera-frame z)."""
        self._renderer.enable_depth_rendering()
        try:
            self._renderer.update_scene(self.scene.data, camera, self._option)
            return self._renderer.render().astype(np.float32)
        finally:
            self._renderer.disable_depth_rendering()

    def _segment(self, camera: str, option: mujoco.MjvOption) -> np.ndarray:
        """(H, W) int64 instance index per pixel, -1 where no object is seen."""
        self._renderer.enable_segmentation_rendering()
        try:
            self._renderer.update_scene(self.scene.data, camera, option)
            seg = self._renderer.render()
        finally:
            self._renderer.disable_segmentation_rendering()
        geom = seg[..., 0]
        is_geom = (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (geom >= 0)
        ids = np.full(geom.shape, -1, dtype=np.int64)
        ids[is_geom] = self._geom_to_instance[geom[is_geom]]
        return ids

    def instance_map(self, camera: str = "top") -> np.ndarray:
        """(H, W) int64: the instance index visible at each pixel, -1 for bins, floor or robot."""
        return self._segment(camera, self._option)

    def amodal_mask(self, index: int, camera: str = "top") -> np.ndarray:
        """(H, W) bool: the full silhouette of instance ``index``, rendered with everything else hidden."""
        geom_group = self.scene.model.geom_group
        geom = self.scene.instances[index].visual_geom
        geom_group[geom] = SOLO_GROUP
        try:
            return self._segment(camera, self._solo_option) == index
        finally:
            geom_group[geom] = OBJECT_VISUAL_GROUP

    def amodal_masks(self, camera: str = "top", indices: list[int] | None = None) -> np.ndarray:
        """(N, H, W) bool amodal masks of the given instances (all when None), in that order."""
        indices = list(range(len(self.scene.instances))) if indices is None else indices
        out = np.zeros((len(indices), self.height, self.width), dtype=bool)
        for row, k in enumerate(indices):
            out[row] = self.amodal_mask(k, camera)
        return out
