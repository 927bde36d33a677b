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

from pilepick.core.instance import Instance
from pilepick.sim.camera import CameraModel
from pilepick.sim.occlusion import OcclusionStatus, occlusion_status
from pilepick.sim.render import SceneRenderer
from pilepick.sim.scene import Scene

# j supports i when the contact forces j exerts on i (normal and friction, summed) push i up by at
# least this share of i's weight and this many newtons. The force's direction, not the contact
# normal's, decides: an object wedged between a wall and a round can is held by side contacts.
SUPPORT_MIN_WEIGHT_SHARE = 0.05
SUPPORT_MIN_FORCE = 1e-3  # N


def mask_bbox(mask: np.ndarray) -> tuple[int, int, int, int]:
    """COCO box ``(x, y, w, h)`` in pixels of a (H, W) bool mask; (0, 0, 0, 0) when empty."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return (0, 0, 0, 0)
    return (int(cols[0]), int(rows[0]), int(cols[-1] - cols[0] + 1), int(rows[-1] - rows[0] + 1))


@dataclass(frozen=True, eq=False, kw_only=True)
class InstanceTruth(Instance):
    """Ground truth of one object instance: an :class:`~pilepick.core.instance.Instance`
    (class id, visible and occluded masks, score 1.0; ``amodal`` derived) with its truth-only fields.

    Attributes:
        class_id: Catalog class id (1-based).
        visible: (H, W) bool, pixels where this object is seen.
        occluded: (H, W) bool, the hidden part of its silhouette (``amodal & ~visible``).
        index: Instance index in the scene (keyword-only).
        name: Catalog class name (keyword-only).
        pose: (7,) world position (m) and quaternion (w, x, y, z) of the body frame (keyword-only).
    """

    index: int
    name: str
    pose: np.ndarray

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
        rests_on: (N, N) bool, ``rests_on[i, j]``: instance i rests on instance j: the contact
            forces j exerts on i (normal and friction, summed over their contacts) push i up by at
            least ``SUPPORT_MIN_WEIGHT_SHARE`` of its weight.
        on_container: (N,) bool, the floor, the walls of the containers (friction included) or the
            robot carry that share of instance i's weight.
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


def upward_forces(scene: Scene) -> np.ndarray:
    """(N, N + 1) float: ``[i, j]`` is the upward (world +z) component, newtons, of the summed
    contact forces, normal and friction, that instance j exerts on instance i; column N holds what
    everything else (floor, containers, robot) exerts on i. From the current state's contacts."""
    model = scene.model
    data = _all_contacts(scene)
    n = len(scene.instances)
    geom_inst = scene.geom_to_instance()
    up = np.zeros((n, n + 1))
    force = np.zeros(6)
    for c in range(data.ncon):
        contact = data.contact[c]
        a, b = int(geom_inst[contact.geom1]), int(geom_inst[contact.geom2])
        if a == b or (a < 0 and b < 0):
            continue
        mujoco.mj_contactForce(model, data, c, force)
        # Contact frame rows: normal (from geom1 to geom2), then the two tangents; the force is
        # what geom1 exerts on geom2, in that frame.
        fz_on_b = float(contact.frame.reshape(3, 3)[:, 2] @ force[:3])
        if b >= 0:
            up[b, a if a >= 0 else n] += fz_on_b
        if a >= 0:
            up[a, b if b >= 0 else n] -= fz_on_b
    return up


def support_graph(scene: Scene) -> SupportGraph:
    """Support relations from the contact forces of the current state (leaves the scene's data unchanged).

    Instance j supports i when j's contact forces on i, normal and friction summed, push i up by
    at least ``SUPPORT_MIN_WEIGHT_SHARE`` of i's weight (and ``SUPPORT_MIN_FORCE``): the force's
    direction decides, not the contact normal's, so an object wedged between side contacts has
    its supporters.
    """
    n = len(scene.instances)
    up = upward_forces(scene)
    gravity = float(np.linalg.norm(scene.model.opt.gravity))
    weight = np.array([scene.model.body_mass[i.body_id] for i in scene.instances]) * gravity
    need = np.maximum(SUPPORT_MIN_WEIGHT_SHARE * weight, SUPPORT_MIN_FORCE)[:, None]
    held = up >= need
    rests_on = held[:, :n].copy()
    np.fill_diagonal(rests_on, False)
    return SupportGraph(rests_on=rests_on, on_container=held[:, n].copy())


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
            visible=visible, occluded=amodal[row] & ~visible, pose=scene.object_pose(k)))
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
