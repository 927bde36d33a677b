"""Piles: drop objects into the source bin from non-overlapping poses and simulate until at rest.

:func:`make_pile` is deterministic: the same seed, catalog and config give the same classes, the
same settled poses and byte-identical rendered images.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from pilepick.assets import Catalog, ObjectModel, ObjectsSource, load_objects
from pilepick.core.errors import InvalidArgumentError, PileGenerationError, UnknownNameError
from pilepick.sim.layout import WorkspaceLayout
from pilepick.sim.scene import PhysicsConfig, RobotConfig, Scene, build_scene


@dataclass(frozen=True)
class PileConfig:
    """How piles are dropped and when they count as settled.

    Attributes:
        drop_fraction: Objects are dropped above the central ``drop_fraction`` of the bin's
            interior (per axis), so that they land on each other and form a pile.
        clearance: Smallest allowed distance between a new object and anything else at its
            initial pose, metres (overlapping initial poses make objects tunnel).
        max_pose_tries: Rejected poses at one height before the drop height is raised.
        wave_size: Objects are dropped in waves of this many, like pouring: each wave lands on
            the previous one (tall columns of objects make them bounce out of the bin).
        wave_time: Simulated time between waves, s.
        lift_step: How much the drop height rises after ``max_pose_tries`` rejections, metres.
        linear_tol: An object is at rest below this mean speed over ``rest_duration``, m/s.
        angular_tol: ... and below this mean angular speed, rad/s.
        rest_duration: The window over which rest is judged, s of sim time.
        min_settle_time: Simulate at least this long, s.
        max_settle_time: A pile not at rest by then is dropped again, s.
        max_redrops: Times objects that ended outside the bin are dropped again onto the pile
            before the whole pile is dropped anew.
        max_attempts: Whole-pile drops tried before :class:`PileGenerationError`.
        fill_limit: The summed bounding-box volume of the objects may be at most this fraction
            of the bin's interior volume (otherwise the bin cannot hold them).
        allow_duplicates: Whether one class may appear more than once in a pile.
    """

    drop_fraction: float = 0.5
    clearance: float = 0.002
    max_pose_tries: int = 20
    wave_size: int = 4
    wave_time: float = 0.25
    lift_step: float = 0.02
    linear_tol: float = 0.01
    angular_tol: float = 0.1
    rest_duration: float = 0.1
    min_settle_time: float = 0.3
    max_settle_time: float = 5.0
    max_redrops: int = 2
    max_attempts: int = 5
    fill_limit: float = 1.0
    allow_duplicates: bool = False

    def __post_init__(self) -> None:
        if not 0 < self.drop_fraction <= 1:
            raise InvalidArgumentError(f"drop_fraction {self.drop_fraction} must be in (0, 1]")
        if self.wave_size < 1:
            raise InvalidArgumentError(f"wave_size {self.wave_size} must be >= 1")
        if self.max_attempts < 1:
            raise InvalidArgumentError(f"max_attempts {self.max_attempts} must be >= 1")


@dataclass
class Pile:
    """A settled pile in its scene.

    Attributes:
        seed: The seed it was made with.
        scene: The compiled scene (model + data) holding the settled objects.
        attempts: How many whole-pile drops it took (1 when the first one settled inside the bin).
        settle_time: Simulated time of the successful drop, s.
        wall_time: Wall-clock time to build and settle, s (not deterministic).
    """

    seed: int
    scene: Scene
    attempts: int
    settle_time: float
    wall_time: float
    config: PileConfig = field(default_factory=PileConfig)

    @property
    def objects(self) -> tuple[ObjectModel, ...]:
        return tuple(inst.model for inst in self.scene.instances)

    @property
    def class_names(self) -> tuple[str, ...]:
        return tuple(obj.name for obj in self.objects)


def class_list(classes: str | int | Sequence[str | int] | None) -> list[str | int] | None:
    """``classes`` as a list: one class name or id is a one-element list; None stays None.

    Raises InvalidArgumentError for an empty sequence, or a value that is neither a name, an id
    nor an ordered sequence of them (a set has no drop order; a dict is not a list of classes).
    """
    if classes is None:
        return None
    if isinstance(classes, (str, int, np.integer)) and not isinstance(classes, (bool, np.bool_)):
        return [classes]
    if isinstance(classes, np.ndarray) and classes.ndim == 1:
        classes = classes.tolist()
    if not isinstance(classes, (list, tuple)):
        raise InvalidArgumentError(f"classes must be a class name or id, or a list of them (one per object, in drop "
                                   f"order), got {type(classes).__name__} {classes!r:.100}")
    if not classes:
        raise InvalidArgumentError("classes is empty; give at least one class name or id (or None for a random draw)")
    return list(classes)


def choose_objects(rng: np.random.Generator, catalog: Catalog, num_objects: int | None,
                   classes: str | int | Sequence[str | int] | None, allow_duplicates: bool) -> list[ObjectModel]:
    """The catalog entries of a pile: ``classes`` (names or class ids, see :func:`class_list`) or a random draw."""
    classes = class_list(classes)
    if classes is None:
        if num_objects is None:
            raise InvalidArgumentError("give num_objects or classes")
        if not allow_duplicates and num_objects > len(catalog):
            raise InvalidArgumentError(
                f"num_objects {num_objects} exceeds the {len(catalog)} classes of the catalog "
                "(allow_duplicates=False)")
        picks = rng.choice(len(catalog), size=num_objects, replace=allow_duplicates)
        return [catalog[int(i)] for i in picks]
    if num_objects is not None and num_objects != len(classes):
        raise InvalidArgumentError(f"num_objects {num_objects} != len(classes) {len(classes)}")
    objects = []
    for c in classes:
        if isinstance(c, (int, np.integer)) and not isinstance(c, bool):
            objects.append(catalog.by_class_id(int(c)))
        elif isinstance(c, str):
            objects.append(catalog.get(c))
        else:
            raise UnknownNameError(f"class {c!r} is neither a class name nor a class id")
    names = [o.name for o in objects]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes and not allow_duplicates:
        raise InvalidArgumentError(f"duplicate classes {dupes} in a pile (set allow_duplicates=True to allow)")
    return objects


def _check_count(objects: Sequence[ObjectModel], layout: WorkspaceLayout, config: PileConfig) -> None:
    if len(objects) < 1:
        raise InvalidArgumentError(f"num_objects {len(objects)} must be >= 1")
    box = layout.source_bin
    capacity = box.inner_size[0] * box.inner_size[1] * (box.wall_height - box.floor_z)
    volume = sum(float(np.prod(o.size)) for o in objects)
    if volume > config.fill_limit * capacity:
        raise InvalidArgumentError(
            f"{len(objects)} objects with {volume * 1e3:.1f} L of bounding boxes exceed what the source bin "
            f"holds ({config.fill_limit:.0%} of {capacity * 1e3:.1f} L)")


def _random_quat(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _penetrates(scene: Scene, index: int, margin: float) -> bool:
    """Whether instance ``index`` comes within ``margin`` metres of any other geom."""
    model, data = scene.model, scene.data
    own = set(scene.instances[index].collision_geoms)
    saved = model.geom_margin.copy()
    model.geom_margin[list(own)] = margin
    try:
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
    finally:
        model.geom_margin[:] = saved
    for c in data.contact[:data.ncon]:
        if (c.geom1 in own) != (c.geom2 in own) and c.dist < margin:
            return True
    return False


def _radius(obj: ObjectModel) -> float:
    """Radius of the object's bounding sphere about its centre of mass (approx.), metres."""
    return 0.5 * float(np.linalg.norm(obj.size))


def _pile_top(scene: Scene, exclude: int) -> float:
    """Upper bound of the height of the objects in the workspace other than ``exclude``, metres."""
    tops = [scene.data.qpos[i.qpos_adr + 2] + _radius(i.model) for i in scene.instances
            if i.index != exclude and not scene.is_parked(i.index)]
    return max(tops, default=0.0)


def _place_above_pile(scene: Scene, k: int, rng: np.random.Generator, config: PileConfig) -> None:
    """Put instance ``k`` at the lowest sampled pose above the bin that touches nothing."""
    box = scene.layout.source_bin
    half = np.array(box.inner_size) * config.drop_fraction / 2
    radius = _radius(scene.instances[k].model)
    z = max(box.floor_z + radius + config.clearance, _pile_top(scene, exclude=k) - radius)
    while True:
        for _ in range(config.max_pose_tries):
            xy = np.array(box.center) + rng.uniform(-half, half)
            scene.set_object_pose(k, np.concatenate([xy, [z], _random_quat(rng)]))
            if not _penetrates(scene, k, config.clearance):
                return
        z += config.lift_step


def _drop(scene: Scene, rng: np.random.Generator, config: PileConfig) -> None:
    """Drop every object into the bin in waves of ``config.wave_size``, stepping in between."""
    model, data = scene.model, scene.data
    for k in range(len(scene.instances)):
        scene.set_object_pose(k, scene.parking_pose(k))
    order = list(range(len(scene.instances)))
    for start in range(0, len(order), config.wave_size):
        if start > 0:
            for _ in range(int(round(config.wave_time / model.opt.timestep))):
                mujoco.mj_step(model, data)
        for k in order[start:start + config.wave_size]:
            _place_above_pile(scene, k, rng, config)
        scene.wake()


def _active_poses(scene: Scene) -> np.ndarray:
    """(N, 7) poses of the objects in the workspace (not parked)."""
    return np.array([scene.object_pose(i.index) for i in scene.instances
                     if not scene.is_parked(i.index)]).reshape(-1, 7)


def _moved(before: np.ndarray, after: np.ndarray) -> tuple[float, float]:
    """Largest translation (m) and rotation (rad) of any object between two (N, 7) pose arrays."""
    if len(before) == 0:
        return 0.0, 0.0
    shift = np.linalg.norm(after[:, :3] - before[:, :3], axis=1).max()
    dots = np.abs(np.einsum("ij,ij->i", after[:, 3:], before[:, 3:])).clip(0.0, 1.0)
    return float(shift), float(2 * np.arccos(dots).max())


def settle(scene: Scene, config: PileConfig = PileConfig()) -> tuple[bool, float]:
    """Step the physics until every object in the workspace is at rest.

    At rest means: over a window of ``rest_duration`` no object moved more than
    ``linear_tol * rest_duration`` nor turned more than ``angular_tol * rest_duration``. Judging
    by displacement rather than instantaneous velocity lets light, thin objects that jitter in
    place (cloths, cards) count as resting. Parked objects (see :meth:`Scene.park_object`) are
    ignored.

    Returns:
        (settled, simulated time in s).
    """
    model, data = scene.model, scene.data
    window = max(1, int(round(config.rest_duration / model.opt.timestep)))
    start = data.time
    before = _active_poses(scene)
    while data.time - start < config.max_settle_time:
        for _ in range(window):
            mujoco.mj_step(model, data)
        after = _active_poses(scene)
        shift, turn = _moved(before, after)
        if (shift < config.linear_tol * config.rest_duration and turn < config.angular_tol * config.rest_duration
                and data.time - start >= config.min_settle_time):
            return True, data.time - start
        before = after
    return False, data.time - start


def objects_outside(scene: Scene) -> list[int]:
    """Indices of the workspace's (not parked) instances whose centre of mass is not in the source bin."""
    box = scene.layout.source_bin
    return [inst.index for inst in scene.instances
            if not scene.is_parked(inst.index) and not box.contains(scene.data.xipos[inst.body_id])]


def make_pile(
    seed: int,
    num_objects: int | None = None,
    classes: str | int | Sequence[str | int] | None = None,
    *,
    catalog: Catalog | None = None,
    layout: WorkspaceLayout | None = None,
    physics: PhysicsConfig | None = None,
    config: PileConfig | None = None,
    robot: RobotConfig | None = None,
    objects: ObjectsSource = None,
    allow_duplicates: bool | None = None,
) -> Pile:
    """Drop objects into the source bin and simulate until all are at rest inside it.

    Args:
        seed: Seed of the class draw and the drop poses (non-negative int).
        num_objects: How many objects, when ``classes`` is None.
        classes: Class names or ids, one per instance, in drop order (one name or id: a
            one-object pile). With ``num_objects`` too, the two must agree.
        catalog: Object catalog; the committed default catalog when None (and ``objects`` is None).
        layout: Workspace geometry.
        physics: Solver settings.
        config: Drop and settling settings.
        robot: A robot to add to the scene (it waits at home, out of the way, while the pile drops).
        objects: The object set instead of ``catalog``: a folder (an external set or a generated
            catalog, see :func:`pilepick.assets.load_objects`) or a :class:`Catalog`.
        allow_duplicates: Whether a class may appear more than once (so that a small set can fill
            a pile); None keeps ``config.allow_duplicates``.

    Raises:
        InvalidArgumentError: Bad counts, duplicate classes, a pile too big for the bin.
        UnknownNameError: A class name or id not in the catalog.
        PileGenerationError: No drop settled inside the bin within ``config.max_attempts``.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidArgumentError(f"seed {seed!r} must be a non-negative int")
    if num_objects is not None and (isinstance(num_objects, bool) or not isinstance(num_objects, (int, np.integer))
                                    or num_objects < 1):
        raise InvalidArgumentError(f"num_objects {num_objects!r} must be an int >= 1")
    t0 = time.perf_counter()
    config = config or PileConfig()
    if allow_duplicates is not None:
        config = replace(config, allow_duplicates=bool(allow_duplicates))
    layout = layout or WorkspaceLayout()
    if catalog is not None and objects is not None:
        raise InvalidArgumentError("give catalog or objects, not both (objects= takes a Catalog too)")
    catalog = load_objects(objects if catalog is None else catalog)
    rng = np.random.default_rng(seed)
    objects = choose_objects(rng, catalog, num_objects, classes, config.allow_duplicates)
    _check_count(objects, layout, config)
    scene = build_scene(objects, layout, physics, robot)
    initial = (scene.data.qpos.copy(), scene.data.qvel.copy())
    for attempt in range(1, config.max_attempts + 1):
        scene.data.qpos[:], scene.data.qvel[:] = initial
        scene.data.time = 0.0
        _drop(scene, rng, config)
        settled, _ = settle(scene, config)
        for _ in range(config.max_redrops):
            escaped = objects_outside(scene)
            if not settled or not escaped:
                break
            for k in escaped:
                scene.park_object(k)
                _place_above_pile(scene, k, rng, config)
            scene.wake()
            settled, _ = settle(scene, config)
        sim_time = scene.data.time
        if settled and not objects_outside(scene):
            scene.data.time = 0.0
            mujoco.mj_forward(scene.model, scene.data)
            return Pile(seed=int(seed), scene=scene, attempts=attempt, settle_time=sim_time,
                        wall_time=time.perf_counter() - t0, config=config)
    raise PileGenerationError(
        f"seed {seed}: no pile of {[o.name for o in objects]} settled inside the source bin in "
        f"{config.max_attempts} attempts")
