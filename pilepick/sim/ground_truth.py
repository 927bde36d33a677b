"""Exact ground truth of a scene seen from a camera: masks, boxes, poses, occlusion and support.

Per instance: the *visible* mask (pixels where the object is the first surface hit), the
*amodal* mask (its silhouette rendered with everything else hidden), the *occluded* mask
(amodal and not visible) and the occlusion ratio (occluded / amodal pixels). The image-based
occlusion graph comes from :func:`pilepick.sim.occlusion.occlusion_status`, the same function
that later runs on a model's predictions; the physical support graph comes from contacts.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pilepick.sim.camera import CameraModel
from pilepick.sim.occlusion import OcclusionStatus, occlusion_status
from pilepick.sim.render import SceneRenderer
from pilepick.sim.scene import Scene

# A contact whose normal is within 60 degrees of vertical counts as one object resting on another.
SUPPORT_MIN_NORMAL_Z = 0.5
SUPPORT_MIN_FORCE = 1e-3  # N


def mask_bbox(mask: np.ndarray) -> tuple[int, int, int, int]:
    """COCO box ``(x, y, w, h)`` in pixels of a (H, W) bool mask; (0, 0, 0, 0) when empty."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return (0, 0, 0, 0)
    return (int(cols[0]), int(rows[0]), int(cols[-1] - cols[0] + 1), int(rows[-1] - rows[0] + 1))


@dataclass(frozen=True)
class InstanceTruth:
    """Ground truth of one object instance.

    Attributes:
        index: Instance index in the scene.
        class_id: Catalog class id (1-based).
        name: Catalog class name.
        visible: (H, W) bool, pixels where this object is seen.
        amodal: (H, W) bool, the object's full silhouette (visible or hidden).
        pose: (7,) world position (m) and quaternion (w, x, y, z) of the body frame.
    """

    index: int
    class_id: int
    name: str
    visible: np.ndarray
    amodal: np.ndarray
    pose: np.ndarray

    @property
    def occluded(self) -> np.ndarray:
        """(H, W) bool, the hidden part of the silhouette."""
        return self.amodal & ~self.visible

    @property
    def occlusion_ratio(self) -> float:
        """Occluded / amodal pixels in [0, 1]; 1.0 for an object outside the view."""
        area = int(self.amodal.sum())
        return 1.0 if area == 0 else float(self.occluded.sum()) / area

    @property
    def bbox(self) -> tuple[int, int, int, int]:
        """Amodal box (x, y, w, h), pixels."""
        return mask_bbox(self.amodal)

    @property
    def visible_bbox(self) -> tuple[int, int, int, int]:
        """Visible box (x, y, w, h), pixels."""
        return mask_bbox(self.visible)


@dataclass(frozen=True)
class SupportGraph:
    """Which object rests on which, from the contacts of the physics state.

    Attributes:
        rests_on: (N, N) bool, ``rests_on[i, j]``: instance i rests on instance j.
        on_container: (N,) bool, instance i touches a container's floor or walls from above.
    """

    rests_on: np.ndarray
    on_container: np.ndarray

    def supporters(self, i: int) -> list[int]:
        """Instances that instance ``i`` rests on."""
        return [int(j) for j in np.flatnonzero(self.rests_on[i])]

    def to_dict(self) -> dict:
        """JSON-ready: ``{"rests_on": [[i, j], ...], "on_container": [...]}``."""
        return {"rests_on": [[int(i), int(j)] for i, j in zip(*np.nonzero(self.rests_on))],
                "on_container": [int(i) for i in np.flatnonzero(self.on_container)]}


def _all_contacts(scene: Scene) -> mujoco.MjData:
    """A copy of the scene's data with every contact computed.

    MuJoCo skips collisions between sleeping bodies, and a forward pass with sleeping off would
    wake the pile and change what happens next; so contacts are computed on a scratch copy.
    """
    model = scene.model
    scratch = mujoco.MjData(model)
    mujoco.mj_copyData(scratch, model, scene.data)
    flags = model.opt.enableflags
    model.opt.enableflags = flags & ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    try:
        mujoco.mj_forward(model, scratch)
    finally:
        model.opt.enableflags = flags
    return scratch


def support_graph(scene: Scene) -> SupportGraph:
    """Support relations from the contacts of the current state (leaves the scene's data unchanged)."""
    model = scene.model
    data = _all_contacts(scene)
    n = len(scene.instances)
    geom_inst = scene.geom_to_instance()
    rests_on = np.zeros((n, n), dtype=bool)
    on_container = np.zeros(n, dtype=bool)
    force = np.zeros(6)
    for c in range(data.ncon):
        contact = data.contact[c]
        a, b = int(geom_inst[contact.geom1]), int(geom_inst[contact.geom2])
        if a == b or (a < 0 and b < 0):
            continue
        mujoco.mj_contactForce(model, data, c, force)
        nz = float(contact.frame[2])  # normal points from geom1 to geom2
        if force[0] < SUPPORT_MIN_FORCE or abs(nz) < SUPPORT_MIN_NORMAL_Z:
            continue
        upper, lower = (b, a) if nz > 0 else (a, b)
        if upper < 0:
            continue  # a container resting on an object does not happen
        if lower < 0:
            on_container[upper] = True
        else:
            rests_on[upper, lower] = True
    return SupportGraph(rests_on=rests_on, on_container=on_container)


@dataclass(frozen=True)
class GroundTruth:
    """Everything known about one view of a scene.

    Attributes:
        camera: The camera model the images were rendered with.
        rgb: (H, W, 3) uint8 colour image.
        depth: (H, W) float32 depth, metres (camera-frame z).
        instance_map: (H, W) int64 visible instance index per pixel, -1 for no object.
        instances: One entry per included scene instance, in scene order.
        occlusion: Image-based occlusion status from the instances' visible and occluded masks;
            its indices are positions in ``instances`` (not scene indices).
        support: Physical support graph, indexed like ``occlusion``.
    """

    camera: CameraModel
    rgb: np.ndarray
    depth: np.ndarray
    instance_map: np.ndarray
    instances: tuple[InstanceTruth, ...]
    occlusion: OcclusionStatus
    support: SupportGraph

    @property
    def visible_masks(self) -> np.ndarray:
        """(N, H, W) bool, in the order of ``instances``."""
        return _stack([i.visible for i in self.instances], self.depth.shape)

    @property
    def occluded_masks(self) -> np.ndarray:
        """(N, H, W) bool, in the order of ``instances``."""
        return _stack([i.occluded for i in self.instances], self.depth.shape)


def _stack(masks: list[np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
    return np.stack(masks) if masks else np.zeros((0, *shape), dtype=bool)


def render_ground_truth(renderer: SceneRenderer, camera: str = "top",
                        indices: list[int] | None = None) -> GroundTruth:
    """Render images and exact per-instance ground truth of ``renderer.scene`` from ``camera``.

    Args:
        renderer: Renderer of the scene at the wanted resolution.
        camera: Camera name.
        indices: Instances to include (default all), e.g. only those still in the source bin.
    """
    scene = renderer.scene
    indices = list(range(len(scene.instances))) if indices is None else list(indices)
    instance_map = renderer.instance_map(camera)
    amodal = renderer.amodal_masks(camera, indices)
    instances = []
    for row, k in enumerate(indices):
        handle = scene.instances[k]
        visible = instance_map == k
        instances.append(InstanceTruth(
            index=k, class_id=handle.class_id, name=handle.name,
            visible=visible, amodal=amodal[row] | visible, pose=scene.object_pose(k)))
    truth = tuple(instances)
    shape = instance_map.shape
    support = support_graph(scene)
    return GroundTruth(
        camera=renderer.camera(camera), rgb=renderer.rgb(camera), depth=renderer.depth(camera),
        instance_map=instance_map, instances=truth,
        occlusion=occlusion_status(_stack([i.visible for i in truth], shape),
                                   _stack([i.occluded for i in truth], shape)),
        support=SupportGraph(rests_on=support.rests_on[np.ix_(indices, indices)],
                             on_container=support.on_container[indices]))
