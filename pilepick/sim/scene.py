"""Build the MuJoCo scene in code with ``mujoco.MjSpec``: floor, bins, box, lights, cameras, objects.

No hand-edited XML: :func:`build_spec` returns an editable ``MjSpec`` (a later layer adds the
robot to it), :func:`compile_scene` compiles it into a :class:`Scene`.

Geom groups (what the default ``MjvOption`` renders is groups 0-2):

* 0: workspace (floor, bins, box), rendered and colliding;
* 1: robot (arm or floating cup), rendered;
* 2: object visual meshes, rendered, never colliding;
* 3: object collision parts, colliding, hidden;
* 5: used transiently to render one object alone (amodal masks).
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from pilepick.assets import ObjectModel
from pilepick.assets.robot import ArmConfig, FloatingCupConfig, add_arm, add_floating_cup
from pilepick.core.errors import InvalidArgumentError
from pilepick.sim.layout import CameraLayout, Container, WorkspaceLayout

WORKSPACE_GROUP = 0
OBJECT_VISUAL_GROUP = 2
OBJECT_COLLISION_GROUP = 3
SOLO_GROUP = 5

# Physics settings that make mesh piles settle fast and stably, chosen by measuring piles: with
# them piles of 8-16 objects settle in about 210-440 steps of 5 ms (README, "Physics piles").
TIMESTEP = 0.005
IMPRATIO = 10.0
OBJECT_CONDIM = 6
OBJECT_FRICTION = (0.8, 0.01, 0.002)

# Where objects wait while not part of the scene: on the floor (whose collision plane is
# infinite), behind the cameras, 0.5 m apart. Metres.
PARKING_X = 10.0
PARKING_SPACING = 0.5
PARKING_Z = 0.3


@dataclass(frozen=True)
class PhysicsConfig:
    """Solver settings of the scene (MuJoCo ``<option>``).

    Attributes:
        sleep_tolerance: When positive, MuJoCo's sleeping is on: bodies (islands of touching
            bodies) that stay slower than this (m/s, rad/s) are put to sleep and skipped by the
            solver until something awake touches them. A resting pile then costs almost nothing
            to simulate while the robot moves. 0 turns sleeping off.
    """

    timestep: float = TIMESTEP
    impratio: float = IMPRATIO
    elliptic_cone: bool = True
    sleep_tolerance: float = 0.01
    condim: int = OBJECT_CONDIM
    friction: tuple[float, float, float] = OBJECT_FRICTION


RobotConfig = ArmConfig | FloatingCupConfig


@dataclass(frozen=True)
class InstanceHandle:
    """Where one object instance lives in the compiled model.

    Attributes:
        index: Instance index, 0-based, the order objects were added.
        model: The object's catalog entry.
        body_id: MuJoCo body id.
        qpos_adr: Start of the free joint's 7 qpos (x, y, z, qw, qx, qy, qz).
        qvel_adr: Start of the free joint's 6 qvel (linear world, angular local).
        visual_geom: Geom id of the rendered mesh.
        collision_geoms: Geom ids of the convex collision parts.
    """

    index: int
    model: ObjectModel
    body_id: int
    qpos_adr: int
    qvel_adr: int
    visual_geom: int
    collision_geoms: tuple[int, ...]

    @property
    def name(self) -> str:
        return self.model.name

    @property
    def class_id(self) -> int:
        return self.model.class_id


@dataclass
class Scene:
    """A compiled scene: model, data and the handles of its object instances."""

    model: mujoco.MjModel
    data: mujoco.MjData
    layout: WorkspaceLayout
    instances: tuple[InstanceHandle, ...]
    workspace_geoms: dict[str, tuple[int, ...]] = field(default_factory=dict)
    robot: RobotConfig | None = None

    def body_to_instance(self) -> np.ndarray:
        """(nbody,) int array: the instance index of each body, -1 for non-object bodies."""
        table = np.full(self.model.nbody, -1, dtype=np.int64)
        for inst in self.instances:
            table[inst.body_id] = inst.index
        return table

    def geom_to_instance(self) -> np.ndarray:
        """(ngeom,) int array: the instance index of each geom, -1 for non-object geoms."""
        return self.body_to_instance()[self.model.geom_bodyid]

    def object_pose(self, index: int) -> np.ndarray:
        """(7,) float: position (m, world) and quaternion (w, x, y, z) of instance ``index``."""
        adr = self.instances[index].qpos_adr
        return self.data.qpos[adr:adr + 7].copy()

    def parking_pose(self, index: int) -> np.ndarray:
        """(7,) pose far from the workspace where instance ``index`` waits outside the scene.

        Parked objects fall onto the floor far behind the cameras, apart from each other;
        :func:`pilepick.sim.pile.settle` ignores them.
        """
        return np.array([PARKING_X + PARKING_SPACING * index, 0.0, PARKING_Z, 1.0, 0.0, 0.0, 0.0])

    def park_object(self, index: int) -> None:
        """Take instance ``index`` out of the workspace (wakes the scene, see :meth:`wake`)."""
        self.set_object_pose(index, self.parking_pose(index))
        self.wake()

    def wake(self) -> None:
        """Wake every sleeping body and update the kinematics (a forward pass with sleeping off).

        MuJoCo does not wake a sleeping body whose pose is set by hand: call this after moving
        objects with :meth:`set_object_pose`.
        """
        flags = self.model.opt.enableflags
        self.model.opt.enableflags = flags & ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        try:
            mujoco.mj_forward(self.model, self.data)
        finally:
            self.model.opt.enableflags = flags

    def is_parked(self, index: int) -> bool:
        """Whether instance ``index`` is out of the workspace (in the parking area)."""
        return bool(self.data.qpos[self.instances[index].qpos_adr] > PARKING_X - PARKING_SPACING)

    def in_source_bin(self) -> list[int]:
        """Indices, ascending, of the instances not parked whose centre of mass is inside the source bin.

        Uses the current ``data.xipos`` (world frame): call ``mujoco.mj_forward`` first after moving
        bodies by hand. The one "still in the bin" test of the robot and the environment.
        """
        return [i.index for i in self.instances
                if not self.is_parked(i.index) and self.layout.source_bin.contains(self.data.xipos[i.body_id])]

    def set_object_pose(self, index: int, pose: np.ndarray) -> None:
        """Place instance ``index`` at a (7,) pose and zero its velocity (call :meth:`wake` after)."""
        inst = self.instances[index]
        self.data.qpos[inst.qpos_adr:inst.qpos_adr + 7] = pose
        self.data.qvel[inst.qvel_adr:inst.qvel_adr + 6] = 0.0


def _add_container(spec: mujoco.MjSpec, box: Container) -> None:
    """A floor slab and four walls, as static box geoms of the world body."""
    cx, cy = box.center
    lx, ly = box.inner_size
    t, h, f = box.wall_thickness, box.wall_height, box.floor_thickness
    slabs = {
        "floor": ((cx, cy, f / 2), (lx / 2 + t, ly / 2 + t, f / 2)),
        "wall_xneg": ((cx - lx / 2 - t / 2, cy, h / 2), (t / 2, ly / 2 + t, h / 2)),
        "wall_xpos": ((cx + lx / 2 + t / 2, cy, h / 2), (t / 2, ly / 2 + t, h / 2)),
        "wall_yneg": ((cx, cy - ly / 2 - t / 2, h / 2), (lx / 2, t / 2, h / 2)),
        "wall_ypos": ((cx, cy + ly / 2 + t / 2, h / 2), (lx / 2, t / 2, h / 2)),
    }
    for part, (pos, half) in slabs.items():
        spec.worldbody.add_geom(
            name=f"{box.name}/{part}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, size=half,
            rgba=box.rgba, group=WORKSPACE_GROUP, condim=3,
        )


def _add_camera(spec: mujoco.MjSpec, cam: CameraLayout) -> None:
    x, y = np.array(cam.xyaxes()[:3]), np.array(cam.xyaxes()[3:])
    z = np.cross(x, y)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([x, y, z]).ravel())
    spec.worldbody.add_camera(name=cam.name, pos=cam.position, quat=quat, fovy=cam.fovy)


def _add_lights(spec: mujoco.MjSpec, layout: WorkspaceLayout) -> None:
    cx, cy = layout.source_bin.center
    spec.worldbody.add_light(
        name="sun", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=(cx, cy, 2.0), dir=(0.1, 0.15, -1.0),
        diffuse=(0.75, 0.75, 0.75), specular=(0.1, 0.1, 0.1), castshadow=False,
    )
    spec.visual.headlight.ambient = (0.35, 0.35, 0.35)
    spec.visual.headlight.diffuse = (0.25, 0.25, 0.25)
    spec.visual.headlight.specular = (0.0, 0.0, 0.0)


#: Largest (width, height) a scene's offscreen renderer draws by default, pixels.
OFFSCREEN_SIZE = (640, 480)


def build_spec(
    objects: Sequence[ObjectModel],
    layout: WorkspaceLayout | None = None,
    physics: PhysicsConfig | None = None,
    robot: RobotConfig | None = None,
    *,
    offscreen_size: tuple[int, int] = OFFSCREEN_SIZE,
) -> mujoco.MjSpec:
    """An ``MjSpec`` of the workspace with one free body per object, all parked (see Scene.parking_pose).

    Args:
        objects: Catalog entries, one per instance (the same class may appear twice).
        layout: Workspace geometry; the default layout when None.
        physics: Solver settings; :class:`PhysicsConfig` defaults when None.
        robot: The arm (:class:`ArmConfig`), the floating cup (:class:`FloatingCupConfig`), or
            None for a scene without robot.
        offscreen_size: Largest (width, height) the offscreen renderer will be asked for.

    Instance ``k``'s body is named ``obj{k}`` and its geoms ``obj{k}/visual`` and ``obj{k}/col{p}``.
    """
    layout = layout or WorkspaceLayout()
    physics = physics or PhysicsConfig()
    spec = mujoco.MjSpec()
    spec.modelname = "pilepick"
    spec.compiler.degree = False  # angles in radians throughout
    spec.option.timestep = physics.timestep
    spec.option.impratio = physics.impratio
    if physics.elliptic_cone:
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    if physics.sleep_tolerance > 0:
        spec.option.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        spec.option.sleep_tolerance = physics.sleep_tolerance
    spec.visual.quality.offsamples = 0  # no MSAA: 4-5x faster, segmentation is unchanged
    spec.visual.global_.offwidth, spec.visual.global_.offheight = offscreen_size
    spec.stat.center = (layout.source_bin.center[0], 0.0, 0.2)
    spec.stat.extent = 1.5

    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=(4.0, 4.0, 0.05),
                            rgba=(0.82, 0.80, 0.76, 1.0), group=WORKSPACE_GROUP)
    for container in layout.containers:
        _add_container(spec, container)
    _add_lights(spec, layout)
    _add_camera(spec, layout.top_camera)
    _add_camera(spec, layout.oblique_camera)
    for k, obj in enumerate(objects):
        add_object(spec, k, obj, physics)
    if _has_external(objects):
        # MuJoCo's compile threads each allocate from their own C heap, which keeps what they
        # freed: with scanned meshes and textures that is ~50 MB more resident memory per process
        # (benchmarks/objects.py), and on 2-4 cores the threads gain nothing once MuJoCo's asset
        # cache holds the set's meshes.
        spec.compiler.usethread = False
    if isinstance(robot, ArmConfig):
        add_arm(spec, robot)
    elif isinstance(robot, FloatingCupConfig):
        add_floating_cup(spec, robot)
    elif robot is not None:
        raise InvalidArgumentError(f"robot {robot!r} must be an ArmConfig, a FloatingCupConfig or None")
    return spec


def add_object(spec: mujoco.MjSpec, k: int, obj: ObjectModel, physics: PhysicsConfig) -> None:
    """Mesh assets (deduplicated by class), a material, and a free body for instance ``k``.

    The body ``obj{k}`` starts parked (see :meth:`Scene.parking_pose`); its geoms are
    ``obj{k}/visual`` (group 2) and ``obj{k}/col{p}`` (group 3).
    """
    key = f"{obj.name}_{obj.class_id}"
    if spec.mesh(f"{key}/visual") is None:
        scale = (obj.scale, obj.scale, obj.scale)
        spec.add_mesh(name=f"{key}/visual", file=str(obj.visual_mesh), scale=scale)
        for p, part in enumerate(obj.collision_meshes):
            col = spec.add_mesh(name=f"{key}/col{p}", file=str(part), scale=scale)
            if obj.max_hull_vertices is not None:
                col.maxhullvert = obj.max_hull_vertices  # fast collision for scanned meshes
        material = spec.add_material(name=f"{key}/material", rgba=(1, 1, 1, 1) if obj.texture else obj.rgba)
        if obj.texture is not None:
            spec.add_texture(name=f"{key}/texture", type=mujoco.mjtTexture.mjTEXTURE_2D, file=str(obj.texture))
            roles = [""] * int(mujoco.mjtTextureRole.mjNTEXROLE)
            roles[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = f"{key}/texture"
            material.textures = roles
    body = spec.worldbody.add_body(name=f"obj{k}", pos=(PARKING_X + PARKING_SPACING * k, 0.0, PARKING_Z))
    body.add_freejoint(name=f"obj{k}/joint")
    body.explicitinertial = True
    body.mass = obj.mass
    body.ipos = obj.com
    body.inertia = obj.inertia
    body.add_geom(name=f"obj{k}/visual", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{key}/visual",
                  material=f"{key}/material", contype=0, conaffinity=0, group=OBJECT_VISUAL_GROUP,
                  density=0.0)
    friction = physics.friction if obj.friction is None else (obj.friction, *physics.friction[1:])
    for p in range(len(obj.collision_meshes)):
        body.add_geom(name=f"obj{k}/col{p}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{key}/col{p}",
                      group=OBJECT_COLLISION_GROUP, condim=physics.condim, friction=friction,
                      density=0.0, rgba=(1, 0, 0, 0.3))


def compile_scene(spec: mujoco.MjSpec, objects: Sequence[ObjectModel],
                  layout: WorkspaceLayout | None = None, robot: RobotConfig | None = None) -> Scene:
    """Compile ``spec`` (from :func:`build_spec` with the same objects and robot) into a :class:`Scene`.

    An arm starts at its home pose, with its position actuators holding it there.
    """
    layout = layout or WorkspaceLayout()
    model = spec.compile()
    if _has_external(objects):
        _return_free_heap()  # the compile's buffers for scanned meshes and textures: ~50-100 MB
    data = mujoco.MjData(model)
    instances = []
    for k, obj in enumerate(objects):
        body_id = model.body(f"obj{k}").id
        joint = model.joint(f"obj{k}/joint")
        instances.append(InstanceHandle(
            index=k, model=obj, body_id=body_id, qpos_adr=int(joint.qposadr[0]), qvel_adr=int(joint.dofadr[0]),
            visual_geom=model.geom(f"obj{k}/visual").id,
            collision_geoms=tuple(model.geom(f"obj{k}/col{p}").id for p in range(len(obj.collision_meshes))),
        ))
    workspace = {
        c.name: tuple(g for g in range(model.ngeom) if model.geom(g).name.startswith(c.name + "/"))
        for c in layout.containers
    }
    workspace["floor"] = (model.geom("floor").id,)
    if isinstance(robot, ArmConfig):
        for i, q in enumerate(robot.home, start=1):
            data.qpos[model.joint(f"arm/joint{i}").qposadr[0]] = q
            data.ctrl[model.actuator(f"arm/act{i}").id] = q
    mujoco.mj_forward(model, data)
    return Scene(model=model, data=data, layout=layout, instances=tuple(instances), workspace_geoms=workspace,
                 robot=robot)


def _has_external(objects: Sequence[ObjectModel]) -> bool:
    """Whether a scene holds objects of an external set (scans: large meshes and textures); the
    catalogs' scenes are built as they always were."""
    return any(obj.kind == "external" for obj in objects)


@functools.cache
def _malloc_trim() -> Callable[[int], int] | None:
    """glibc's ``malloc_trim``, or None off glibc (macOS, Windows, musl without it)."""
    try:
        return ctypes.CDLL(None).malloc_trim
    except (OSError, TypeError, AttributeError):
        return None


def _return_free_heap() -> None:
    """Hand the C heap's free pages back to the system (glibc keeps them after ``free``): about
    3 ms; a no-op off glibc."""
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


def build_scene(objects: Sequence[ObjectModel], layout: WorkspaceLayout | None = None,
                physics: PhysicsConfig | None = None, robot: RobotConfig | None = None) -> Scene:
    """:func:`build_spec` then :func:`compile_scene`: the scene with every object parked."""
    layout = layout or WorkspaceLayout()
    return compile_scene(build_spec(objects, layout, physics, robot), objects, layout, robot)
