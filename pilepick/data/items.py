"""Instance images (the paper's *ItemData* analogue): every object alone on black, a few views each.

The paper learns from 4-6 photos per object taken on a black background. Here each catalog
object is rendered alone in a small MuJoCo scene of its own (no floor, no bin: the background
is black), resting on one of its faces with a random yaw and tilt, under a key light of random
direction and intensity, with faint sensor noise. Each view comes with its exact silhouette
from the segmentation render.

On-disk layout of an item folder::

    DIR/items.json                  the index (see :func:`write_items`)
    DIR/<object>/view_K.png         (S, S, 3) uint8 RGB
    DIR/<object>/mask_K.png         (S, S) uint8, 0 background / 255 object

Photos a user brings (``items_from_photos``) use the same layout, with masks extracted by
:mod:`pilepick.data.foreground` and no metric scale (``px_per_m`` null).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import mujoco
import numpy as np
from tqdm import tqdm

from pilepick.assets import ObjectModel
from pilepick.core.checks import IMAGE_SUFFIXES
from pilepick.core.io import atomic_write_bytes, read_mask, read_rgb, write_mask, write_rgb
from pilepick.data.records import Category
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError
from pilepick.sim.scene import PhysicsConfig, add_object

if TYPE_CHECKING:  # the foreground module needs torch; it is imported where it is used
    from pilepick.data.foreground import CNNConfig, ThresholdConfig

__all__ = [
    "ITEMS_INDEX",
    "ExtractionReport",
    "ItemObject",
    "ItemSet",
    "ItemView",
    "ItemsConfig",
    "evaluate_extraction",
    "items_from_photos",
    "photo_files",
    "read_items",
    "render_items",
    "write_items",
]

ITEMS_INDEX = "items.json"
_CAMERA = "item_cam"


@dataclass(frozen=True)
class ItemsConfig:
    """How instance images are rendered.

    Attributes:
        views: Views per object (the paper's ItemData has 4-6).
        size: Width and height of each (square) view, pixels.
        fovy: Vertical field of view of the camera, degrees.
        fill: The silhouette of the object's bounding sphere spans this fraction of the image.
        tilt_deg: Largest random tilt of the resting pose away from face-up, degrees.
        min_face_ratio: Only faces whose (bounding-box) area is at least this fraction of the
            largest face are put up, so that views show poses the object can rest in (a flat
            binder is seen from its front and back, not edge-on).
        key_intensity: Range of the key light's diffuse intensity (0-1, uniform draw).
        ambient: Range of the ambient light (0-1, uniform draw).
        backdrop_level: Mean grey level of the black backdrop (real "black" cloth under a lamp is
            not 0); 0 gives a pure black background.
        backdrop_variation: Relative spatial variation of the backdrop (a smooth random field
            and a brighter centre, like a lamp's spot), in [0, 1].
        noise_std: Standard deviation of Gaussian sensor noise added to the RGB, grey levels.
        seed: Seed of poses, lights and noise; object ``c`` uses ``default_rng([seed, c])``.
    """

    views: int = 6
    size: int = 160
    fovy: float = 30.0
    fill: float = 0.8
    tilt_deg: float = 20.0
    min_face_ratio: float = 0.3
    key_intensity: tuple[float, float] = (0.35, 0.9)
    ambient: tuple[float, float] = (0.05, 0.35)
    backdrop_level: float = 12.0
    backdrop_variation: float = 0.6
    noise_std: float = 2.0
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.views, bool) or not isinstance(self.views, int) or not 1 <= self.views <= 64:
            raise InvalidArgumentError(f"views {self.views!r} must be an int in 1..64")
        if not 16 <= self.size <= 1024:
            raise InvalidArgumentError(f"size {self.size} must be in 16..1024 pixels")
        if not 0.0 <= self.min_face_ratio <= 1.0:
            raise InvalidArgumentError(f"min_face_ratio {self.min_face_ratio} must be in [0, 1]")
        if not 1.0 <= self.fovy <= 120.0 or not 0.1 <= self.fill <= 1.0:
            raise InvalidArgumentError(f"fovy {self.fovy} must be in [1, 120] and fill {self.fill} in [0.1, 1]")
        for name in ("key_intensity", "ambient"):
            lo, hi = getattr(self, name)
            if not 0.0 <= lo <= hi <= 1.0:
                raise InvalidArgumentError(f"{name} {getattr(self, name)} must be a range within [0, 1]")
        if not 0.0 <= self.backdrop_level <= 128.0 or not 0.0 <= self.backdrop_variation <= 1.0:
            raise InvalidArgumentError(f"backdrop_level {self.backdrop_level} must be in [0, 128] and "
                                       f"backdrop_variation {self.backdrop_variation} in [0, 1]")
        if self.noise_std < 0 or self.seed < 0:
            raise InvalidArgumentError(f"noise_std {self.noise_std} and seed {self.seed} must be >= 0")


@dataclass
class ItemView:
    """One instance image.

    Attributes:
        rgb: (S, S, 3) uint8 RGB.
        mask: (S, S) bool foreground mask.
        px_per_m: Pixels per metre at the object's centre (metric scale of the view), or None
            when unknown (photos).
        meta: JSON-ready extras (pose, lighting, mask source).
    """

    rgb: np.ndarray
    mask: np.ndarray
    px_per_m: float | None = None
    meta: dict[str, Any] = field(default_factory=dict)


@dataclass
class ItemObject:
    """The views of one object class."""

    name: str
    class_id: int
    views: list[ItemView]


@dataclass
class ItemSet:
    """Instance images of several objects.

    Attributes:
        objects: One entry per class, in class-id order.
        info: JSON-ready metadata (the config that made them, the mask source).
        root: Folder the set was read from, or None.
    """

    objects: list[ItemObject]
    info: dict[str, Any] = field(default_factory=dict)
    root: Path | None = None

    @property
    def categories(self) -> list[Category]:
        """COCO categories of the objects, sorted by class id."""
        return [Category(id=o.class_id, name=o.name) for o in sorted(self.objects, key=lambda o: o.class_id)]

    @property
    def num_views(self) -> int:
        return sum(len(o.views) for o in self.objects)


# --- rendering -------------------------------------------------------------------------------


class _ItemScene:
    """All objects of a catalog in one model, parked; one at a time is moved under the camera."""

    def __init__(self, objects: Sequence[ObjectModel], config: ItemsConfig) -> None:
        spec = mujoco.MjSpec()
        spec.modelname = "pilepick_items"
        spec.visual.quality.offsamples = 0
        spec.visual.global_.offwidth = spec.visual.global_.offheight = config.size
        spec.stat.extent = 1.0  # znear = 1 cm
        spec.visual.headlight.diffuse = (0.1, 0.1, 0.1)
        spec.visual.headlight.specular = (0.0, 0.0, 0.0)
        # MuJoCo cameras look along their -z axis: this one looks straight down.
        spec.worldbody.add_camera(name=_CAMERA, pos=(0.0, 0.0, 1.0), fovy=config.fovy)
        spec.worldbody.add_light(name="key", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=(0, 0, 3),
                                 dir=(0.0, 0.0, -1.0), diffuse=(0.7, 0.7, 0.7), specular=(0.15, 0.15, 0.15),
                                 castshadow=False)
        physics = PhysicsConfig()
        for k, obj in enumerate(objects):
            add_object(spec, k, obj, physics)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.objects = list(objects)
        self.config = config
        self._qpos = [int(self.model.joint(f"obj{k}/joint").qposadr[0]) for k in range(len(objects))]
        self._geoms = [self.model.geom(f"obj{k}/visual").id for k in range(len(objects))]
        self._cam = self.model.camera(_CAMERA).id
        # The visual mesh's bounding sphere: centre in the body frame, radius (m).
        self.centres = [self.model.geom_pos[g].copy() for g in self._geoms]
        self.radii = [float(self.model.geom_rbound[g]) for g in self._geoms]
        self._parked = self.data.qpos.copy()
        self._renderer = mujoco.Renderer(self.model, height=config.size, width=config.size)

    def close(self) -> None:
        self._renderer.close()

    def render(self, k: int, rotation: np.ndarray, distance: float,
               light_dir: np.ndarray, key: float, ambient: float) -> tuple[np.ndarray, np.ndarray]:
        """(S, S, 3) uint8 RGB and (S, S) bool mask of object ``k`` rotated by ``rotation`` (3, 3)."""
        model, data = self.model, self.data
        data.qpos[:] = self._parked
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rotation.ravel())
        # The bounding sphere's centre goes to the world origin, under the camera.
        data.qpos[self._qpos[k]:self._qpos[k] + 7] = np.concatenate([-rotation @ self.centres[k], quat])
        model.cam_pos[self._cam] = (0.0, 0.0, distance)
        model.light_dir[0] = light_dir
        model.light_diffuse[0] = key
        model.vis.headlight.ambient[:] = ambient
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        self._renderer.update_scene(data, _CAMERA)
        rgb = self._renderer.render().copy()
        self._renderer.enable_segmentation_rendering()
        try:
            self._renderer.update_scene(data, _CAMERA)
            seg = self._renderer.render()
        finally:
            self._renderer.disable_segmentation_rendering()
        mask = (seg[..., 0] == self._geoms[k]) & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM))
        return rgb, mask


def _face_up_rotations(size: Sequence[float], min_ratio: float) -> list[np.ndarray]:
    """Rotations putting faces up, largest first (+ then - side of each axis).

    Faces smaller than ``min_ratio`` times the largest are left out.
    """
    sx, sy, sz = size
    areas = {0: sy * sz, 1: sx * sz, 2: sx * sy}  # area seen from above when axis a points up
    largest = max(areas.values())
    out = []
    for axis in sorted((a for a in areas if areas[a] >= min_ratio * largest), key=lambda a: (-areas[a], -a)):
        for sign in (1.0, -1.0):
            up = np.zeros(3)
            up[axis] = sign
            out.append(_rotation_taking(up, np.array([0.0, 0.0, 1.0])))
    return out


def _rotation_taking(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) rotation taking unit vector ``a`` to unit vector ``b``."""
    v, c = np.cross(a, b), float(np.dot(a, b))
    if np.linalg.norm(v) < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        return _axis_angle(np.cross(a, perp) / np.linalg.norm(np.cross(a, perp)), math.pi)
    return _axis_angle(v / np.linalg.norm(v), math.atan2(np.linalg.norm(v), c))


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def _view_params(rng: np.random.Generator, obj: ObjectModel, k: int, config: ItemsConfig) -> dict[str, Any]:
    faces = _face_up_rotations(obj.size, config.min_face_ratio)
    yaw = _axis_angle(np.array([0.0, 0.0, 1.0]), rng.uniform(-math.pi, math.pi))
    phi = rng.uniform(-math.pi, math.pi)
    tilt = _axis_angle(np.array([math.cos(phi), math.sin(phi), 0.0]),
                       math.radians(rng.uniform(0.0, config.tilt_deg)))
    rotation = tilt @ yaw @ faces[k % len(faces)]
    azimuth, elevation = rng.uniform(-math.pi, math.pi), rng.uniform(math.radians(30), math.radians(90))
    light_dir = -np.array([math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth),
                           math.sin(elevation)])
    return {"rotation": rotation, "light_dir": light_dir, "key": float(rng.uniform(*config.key_intensity)),
            "ambient": float(rng.uniform(*config.ambient))}


def _backdrop(rng: np.random.Generator, size: int, config: ItemsConfig) -> np.ndarray:
    """(S, S, 1) float32 grey levels of the dark backdrop: a smooth random field times a spot."""
    coarse = rng.uniform(-1.0, 1.0, (4, 4)).astype(np.float32)
    field = cv2.resize(coarse, (size, size), interpolation=cv2.INTER_CUBIC)
    r = np.hypot(*np.mgrid[-1:1:size * 1j, -1:1:size * 1j]).astype(np.float32)
    spot = 1.0 - 0.5 * np.clip(r / 1.5, 0.0, 1.0)  # brighter under the lamp
    level = config.backdrop_level * spot * (1.0 + config.backdrop_variation * 0.5 * field)
    return level[..., None]


def _photograph(rng: np.random.Generator, rgb: np.ndarray, mask: np.ndarray, config: ItemsConfig) -> np.ndarray:
    """Put the render on the backdrop and add sensor noise; (S, S, 3) uint8."""
    image = rgb.astype(np.float32)
    if config.backdrop_level > 0:
        image = np.where(mask[..., None], image, _backdrop(rng, rgb.shape[0], config))
    if config.noise_std > 0:
        image = image + rng.normal(0.0, config.noise_std, rgb.shape).astype(np.float32)
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def render_items(objects: Sequence[ObjectModel], config: ItemsConfig | None = None, *,
                 progress: bool = False) -> ItemSet:
    """Render ``config.views`` instance images of every object, alone on black, with exact masks.

    Args:
        objects: Catalog entries (a :class:`~pilepick.assets.Catalog` or any subset), unique names.
        config: Rendering settings.
        progress: Show a tqdm progress bar.

    Deterministic: the same objects and config give byte-identical images, and each object's views
    depend only on ``config.seed`` and its class id.
    """
    config = config or ItemsConfig()
    objects = list(objects)
    if not objects:
        raise InvalidArgumentError("render_items needs at least one object")
    names = [o.name for o in objects]
    if len(set(names)) != len(names):
        raise InvalidArgumentError(f"object names must be unique, got {names}")
    focal = 0.5 * config.size / math.tan(math.radians(config.fovy) / 2)
    scene = _ItemScene(objects, config)
    out = []
    try:
        for k, obj in enumerate(tqdm(objects, desc="items", unit="object", disable=not progress)):
            rng = np.random.default_rng([config.seed, obj.class_id])
            # Perspective: the sphere's silhouette spans the half angle asin(radius / distance).
            half_angle = math.atan(config.fill * math.tan(math.radians(config.fovy) / 2))
            distance = scene.radii[k] / math.sin(half_angle)
            views = []
            for v in range(config.views):
                p = _view_params(rng, obj, v, config)
                rgb, mask = scene.render(k, p["rotation"], distance, p["light_dir"], p["key"], p["ambient"])
                rgb = _photograph(rng, rgb, mask, config)
                views.append(ItemView(rgb=rgb, mask=mask, px_per_m=focal / distance, meta={
                    "rotation": np.round(p["rotation"], 6).tolist(), "distance_m": round(distance, 6),
                    "light_dir": np.round(p["light_dir"], 6).tolist(), "key_light": round(p["key"], 6),
                    "ambient": round(p["ambient"], 6), "mask_source": "sim"}))
            out.append(ItemObject(name=obj.name, class_id=obj.class_id, views=views))
    finally:
        scene.close()
    return ItemSet(objects=out, info={"source": "render", "mask_source": "sim", "config": asdict(config)})


# --- item folders ----------------------------------------------------------------------------


def write_items(out_dir: Path | str, items: ItemSet, *, progress: bool = False) -> Path:
    """Write ``items`` as an item folder (see the module docstring); returns the index path.

    The index ``items.json``::

        {"version": 1, "info": {...},
         "objects": [{"name", "class_id",
                      "views": [{"image": "<name>/view_K.png", "mask": "<name>/mask_K.png",
                                 "px_per_m": float | null, **meta}]}]}
    """
    out = Path(out_dir)
    entries = []
    for obj in tqdm(items.objects, desc="write items", unit="object", disable=not progress):
        views = []
        for v, view in enumerate(obj.views):
            image, mask = f"{obj.name}/view_{v}.png", f"{obj.name}/mask_{v}.png"
            write_rgb(out / image, view.rgb)
            write_mask(out / mask, view.mask)
            views.append({"image": image, "mask": mask, "px_per_m": view.px_per_m, **view.meta})
        entries.append({"name": obj.name, "class_id": obj.class_id, "views": views})
    index = out / ITEMS_INDEX
    text = json.dumps({"version": 1, "info": items.info, "objects": entries}, indent=1, allow_nan=False)
    atomic_write_bytes(index, text.encode("utf-8"))
    return index


def read_items(folder: Path | str) -> ItemSet:
    """Read an item folder written by :func:`write_items` (or ``items_from_photos``).

    Raises:
        AssetFileError: no index, or a listed image or mask is missing (the message names it).
        CorruptFileError: invalid index JSON, a bad entry, an undecodable image, or a mask whose
            size differs from its image's.
    """
    root = Path(folder)
    index = root / ITEMS_INDEX if root.is_dir() or not root.suffix else root
    root = index.parent
    if not index.is_file():
        raise AssetFileError(f"item index {str(index)!r} does not exist; expected an item folder "
                             f"with {ITEMS_INDEX} (run `pilepick dataset items`)")
    try:
        data = json.loads(index.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CorruptFileError(f"item index {str(index)!r} is not valid JSON: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("objects"), list) or not data["objects"]:
        raise CorruptFileError(f"item index {str(index)!r}: expected an object with a non-empty 'objects' list")
    objects = [_read_object(root, index, k, entry) for k, entry in enumerate(data["objects"])]
    info = data.get("info", {})
    return ItemSet(objects=objects, info=info if isinstance(info, dict) else {}, root=root)


def _read_object(root: Path, index: Path, k: int, entry: Any) -> ItemObject:
    where = f"item index {str(index)!r}: objects[{k}]"
    if not isinstance(entry, dict):
        raise CorruptFileError(f"{where} is a {type(entry).__name__}, expected an object")
    name, class_id, views = entry.get("name"), entry.get("class_id"), entry.get("views")
    if not isinstance(name, str) or not name:
        raise CorruptFileError(f"{where}.name is {name!r}, expected a non-empty str")
    if isinstance(class_id, bool) or not isinstance(class_id, int) or class_id < 1:
        raise CorruptFileError(f"{where}.class_id is {class_id!r}, expected an int >= 1")
    if not isinstance(views, list) or not views:
        raise CorruptFileError(f"{where}.views must be a non-empty list")
    out = []
    for v, view in enumerate(views):
        if not isinstance(view, dict) or not isinstance(view.get("image"), str) or not isinstance(
                view.get("mask"), str):
            raise CorruptFileError(f"{where}.views[{v}] needs 'image' and 'mask' file names")
        px = view.get("px_per_m")
        if px is not None and (isinstance(px, bool) or not isinstance(px, (int, float)) or not px > 0):
            raise CorruptFileError(f"{where}.views[{v}].px_per_m is {px!r}, expected a positive number or null")
        rgb = read_rgb(root / view["image"])
        mask = read_mask(root / view["mask"])
        if mask.shape != rgb.shape[:2]:
            raise CorruptFileError(f"mask {str(root / view['mask'])!r} is {mask.shape[1]}x{mask.shape[0]}, "
                                   f"its image {view['image']!r} is {rgb.shape[1]}x{rgb.shape[0]}")
        meta = {key: value for key, value in view.items() if key not in ("image", "mask", "px_per_m")}
        out.append(ItemView(rgb=rgb, mask=mask, px_per_m=None if px is None else float(px), meta=meta))
    return ItemObject(name=name, class_id=class_id, views=out)


def photo_files(folder: Path) -> list[Path]:
    """Image files directly in ``folder``, sorted by name."""
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)


def items_from_photos(photo_dir: Path | str, method: str = "cnn", *, cnn: Any = None,
                      progress: bool = False) -> ItemSet:
    """Instance images from a user's photos (objects on a dark background, no masks).

    ``photo_dir`` holds one subfolder per object (the folder name is the class name; class ids
    are 1, 2, ... in name order), each with a few photos; a folder of photos with no subfolders
    is one object named after the folder. Masks are extracted with
    :func:`pilepick.data.foreground.extract_masks` (``method`` "threshold" or "cnn"; the CNN,
    configured by ``cnn``, a :class:`~pilepick.data.foreground.CNNConfig`, is trained on the
    threshold masks of all the photos, as the paper does). Views have no metric scale
    (``px_per_m`` None).
    """
    from pilepick.data.foreground import extract_masks  # torch is needed only here

    root = Path(photo_dir)
    if not root.is_dir():
        raise AssetFileError(f"photo folder {str(root)!r} does not exist or is not a folder")
    subfolders = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    groups = [(p.name, photo_files(p)) for p in subfolders] or [(root.name, photo_files(root))]
    groups = [(name, files) for name, files in groups if files]
    if not groups:
        raise AssetFileError(f"photo folder {str(root)!r} has no images ({', '.join(IMAGE_SUFFIXES)})")
    images = [read_rgb(f) for _, files in groups for f in files]
    masks = extract_masks(images, method=method, cnn=cnn, progress=progress)
    objects, pos = [], 0
    for class_id, (name, files) in enumerate(groups, start=1):
        views = []
        for f in files:
            views.append(ItemView(rgb=images[pos], mask=masks[pos], px_per_m=None,
                                  meta={"source": f.relative_to(root).as_posix(), "mask_source": method}))
            pos += 1
        objects.append(ItemObject(name=name, class_id=class_id, views=views))
    return ItemSet(objects=objects, info={"source": "photos", "photo_dir": str(root), "mask_source": method})


# --- scoring mask extraction -----------------------------------------------------------------


@dataclass
class ExtractionReport:
    """IoU of extracted masks against exact ones.

    Attributes:
        names: Object name of each scored view.
        threshold_iou: (V,) IoU of the threshold masks, per view.
        cnn_iou: (V,) IoU of the CNN masks, per view.
        cnn_train_time: Wall-clock training time of the CNN, s.
    """

    names: list[str]
    threshold_iou: np.ndarray
    cnn_iou: np.ndarray
    cnn_train_time: float

    @property
    def mean_threshold(self) -> float:
        """Mean over objects of each object's mean view IoU (thresholding)."""
        return self._per_object_mean(self.threshold_iou)

    @property
    def mean_cnn(self) -> float:
        """Mean over objects of each object's mean view IoU (CNN)."""
        return self._per_object_mean(self.cnn_iou)

    def per_object(self) -> dict[str, tuple[float, float]]:
        """Object name -> (threshold IoU, CNN IoU), means over its views."""
        names = np.asarray(self.names)
        return {n: (float(self.threshold_iou[names == n].mean()), float(self.cnn_iou[names == n].mean()))
                for n in dict.fromkeys(self.names)}

    def _per_object_mean(self, iou: np.ndarray) -> float:
        names = np.asarray(self.names)
        return float(np.mean([iou[names == n].mean() for n in dict.fromkeys(self.names)]))


def evaluate_extraction(items: ItemSet, threshold: ThresholdConfig | None = None,
                        cnn: CNNConfig | None = None, *, progress: bool = False) -> ExtractionReport:
    """Score thresholding and the CNN against the exact masks of an item set.

    Args:
        items: An item set whose masks are exact (rendered items).
        threshold: Thresholding settings (also the CNN's labels).
        cnn: CNN settings. The CNN is trained on the threshold masks of all the set's views and
            scored on the same views, as in the paper (no exact mask is seen in training).
    """
    from pilepick.data.foreground import ThresholdConfig, mask_iou, threshold_mask, train_foreground_cnn  # torch

    threshold = threshold or ThresholdConfig()
    views = [(obj.name, view) for obj in items.objects for view in obj.views]
    if not views:
        raise InvalidArgumentError("the item set has no views to score")
    images = [v.rgb for _, v in views]
    labels = [threshold_mask(image, threshold) for image in images]
    model = train_foreground_cnn(images, labels, cnn, progress=progress)
    cnn_masks = [model.predict(image) for image in images]
    return ExtractionReport(
        names=[n for n, _ in views],
        threshold_iou=np.array([mask_iou(m, v.mask) for m, (_, v) in zip(labels, views)]),
        cnn_iou=np.array([mask_iou(m, v.mask) for m, (_, v) in zip(cnn_masks, views)]),
        cnn_train_time=model.train_time)
