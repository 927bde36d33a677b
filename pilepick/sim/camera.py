"""Pinhole camera model of a MuJoCo camera: intrinsics, pose, and pixel <-> 3-D conversions.

Conventions: the *camera frame* is OpenCV's (x right, y down, z forward along the optical axis),
not MuJoCo's (which looks along -z with y up). Pixel ``(row, col)`` has its centre at
``u = col + 0.5``, ``v = row + 0.5``. Depth is the z coordinate in the camera frame, metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from pilepick.core.errors import InvalidArgumentError, UnknownNameError

# MuJoCo camera axes -> OpenCV camera axes (flip y and z).
_MJ_TO_CV = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics and world pose of one camera at one resolution.

    Attributes:
        name: Camera name in the model.
        width: Image width, pixels.
        height: Image height, pixels.
        K: (3, 3) intrinsic matrix, pixels.
        position: (3,) optical centre in the world, metres.
        rotation: (3, 3) world-from-camera rotation (columns: camera x, y, z axes in the world).
    """

    name: str
    width: int
    height: int
    K: np.ndarray
    position: np.ndarray
    rotation: np.ndarray

    @classmethod
    def from_mujoco(cls, model: mujoco.MjModel, data: mujoco.MjData, name: str,
                    width: int, height: int) -> CameraModel:
        """Read the camera ``name`` from a model whose kinematics are up to date (mj_forward)."""
        cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
        if cam_id < 0:
            names = [model.camera(i).name for i in range(model.ncam)]
            raise UnknownNameError(f"unknown camera {name!r}; the model has {names}")
        fovy = np.deg2rad(model.cam_fovy[cam_id])
        f = 0.5 * height / np.tan(fovy / 2)
        K = np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])
        rotation = data.cam_xmat[cam_id].reshape(3, 3) @ _MJ_TO_CV
        return cls(name, width, height, K, data.cam_xpos[cam_id].copy(), rotation)

    def to_dict(self) -> dict:
        """JSON-ready description (metres, row-major matrices)."""
        return {"name": self.name, "width": self.width, "height": self.height, "K": self.K.tolist(),
                "position": self.position.tolist(), "rotation": self.rotation.tolist()}

    def check_pixel(self, row: float, col: float) -> tuple[int, int]:
        """``(row, col)`` as ints, or InvalidArgumentError if not integer or outside the image."""
        for label, value, size in (("row", row, self.height), ("col", col, self.width)):
            if not np.isfinite(value) or float(value) != int(value):
                raise InvalidArgumentError(f"pixel {label} {value!r} is not an integer")
            if not 0 <= int(value) < size:
                raise InvalidArgumentError(f"pixel {label} {int(value)} is outside [0, {size})")
        return int(row), int(col)

    def pixel_ray(self, row: float, col: float) -> np.ndarray:
        """(3,) direction in the camera frame through the pixel centre, with z = 1."""
        u, v = col + 0.5, row + 0.5
        return np.array([(u - self.K[0, 2]) / self.K[0, 0], (v - self.K[1, 2]) / self.K[1, 1], 1.0])

    def pixel_to_world(self, row: float, col: float, depth: float) -> np.ndarray:
        """(3,) world point (metres) seen at a pixel with the given depth (metres)."""
        return self.position + self.rotation @ (self.pixel_ray(row, col) * depth)

    def world_to_pixel(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> (N, 2) float (row, col) pixel coordinates (not rounded)."""
        cam = (np.atleast_2d(points) - self.position) @ self.rotation
        uv = cam @ self.K.T
        uv = uv[:, :2] / uv[:, 2:3]
        return np.column_stack([uv[:, 1] - 0.5, uv[:, 0] - 0.5])

    def depth_to_points(self, depth: np.ndarray) -> np.ndarray:
        """(H, W) depth (metres) -> (H, W, 3) world points (metres)."""
        if depth.shape != (self.height, self.width):
            raise InvalidArgumentError(f"depth shape {depth.shape} != camera size {(self.height, self.width)}")
        rows, cols = np.mgrid[0:self.height, 0:self.width]
        x = (cols + 0.5 - self.K[0, 2]) / self.K[0, 0] * depth
        y = (rows + 0.5 - self.K[1, 2]) / self.K[1, 1] * depth
        cam = np.stack([x, y, depth], axis=-1)
        return cam @ self.rotation.T + self.position

    def polygon_mask(self, corners: np.ndarray) -> np.ndarray:
        """(H, W) bool: the pixels whose centres fall inside the image of a convex planar polygon.

        Args:
            corners: (N, 3) world points (metres), N >= 3, in order around the polygon, all in
                front of the camera.
        """
        corners = np.asarray(corners, float)
        if corners.ndim != 2 or corners.shape[1] != 3 or len(corners) < 3:
            raise InvalidArgumentError(f"corners must have shape (N >= 3, 3), got {corners.shape}")
        if np.any((corners - self.position) @ self.rotation[:, 2] <= 0):
            raise InvalidArgumentError("every corner must lie in front of the camera")
        rows_cols = self.world_to_pixel(corners)
        # cv2 wants (x, y) = (col, row) of pixel corners: centres are at +0.5; 4 bits of subpixel.
        xy = np.round((rows_cols[:, ::-1] + 0.5) * 16 - 8).astype(np.int32)
        mask = np.zeros((self.height, self.width), np.uint8)
        cv2.fillConvexPoly(mask, xy, 1, lineType=cv2.LINE_8, shift=4)
        return mask.astype(bool)
