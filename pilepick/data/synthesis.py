"""2D image synthesis of piles from instance images, with visible and occluded ground truth.

As in the paper: instance images (their foreground cut out by the mask) are stacked in random
order and at random places onto an image of the empty source bin, up to ``max_objects``, stopping
once the objects cover ``coverage_limit`` of the bin region. A later paste lies on top of an
earlier one, so the paste order gives every instance's visible mask (where it is the top paste)
and occluded mask (the rest of its own mask). Instances with no visible pixel are dropped.

Per object, before pasting (:class:`AugmentConfig`): HSV S and V scaling, an affine transform
(scale, translation, rotation, shear) and Gaussian blending of the cut-out's edge. The defaults
follow the **paper's** ranges, drawn continuously; probabilities follow the authors' code where
it has one (affine 0.8) and are 0.5 for the colour step (the paper gives none) and 1 for
blending (the paper blends every paste). The authors' code's extra steps, R/G channel scaling and
an affine of the whole image, are options, off by default; :meth:`AugmentConfig.authors_code`
and ``SynthConfig(image_affine=True)`` give the code's settings.

Scale: each instance image is resized so that the object appears as large as it does in the
sim's top view at the synthesis resolution (the metric scale recorded with rendered items), or to
a fixed area (``SynthConfig.object_area``; the authors used 180 x 180 px at their resolution).
"""

from __future__ import annotations

import json
import math
import shutil
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

from pilepick.core.instance import Instance
from pilepick.core.io import atomic_write_bytes, write_rgb
from pilepick.data.annotations import write_annotations
from pilepick.data.records import AnnotationSet, Category, ImageRecord, InstanceRecord
from pilepick.data.items import ItemSet
from pilepick.core.errors import InvalidArgumentError
from pilepick.sim.layout import WorkspaceLayout
from pilepick.sim.occlusion import occlusion_status

__all__ = [
    "AugmentConfig",
    "BinView",
    "SynthConfig",
    "SynthDatasetSummary",
    "SynthImage",
    "SynthInstance",
    "Synthesizer",
    "build_synth_dataset",
    "render_empty_bin",
]

_PAD = 3  # pixels of margin around a cut-out, room for the blur to spread


@dataclass(frozen=True)
class AugmentConfig:
    """Per-object augmentation (paper defaults; see the module docstring).

    Attributes:
        hsv_prob: Probability of scaling S and V.
        sv_scale: Range of the S and V factors; drawn log-uniformly (as likely to halve as to
            double), independently for S and V.
        affine_prob: Probability of the affine transform (else only the base scale).
        scale: Range of the affine's scale factor (on top of the base scale).
        translate: Largest shift of the paste position, pixels.
        rotate: Largest rotation, degrees.
        shear: Largest shear, degrees.
        blur_prob: Probability of Gaussian blending of the cut-out's edge.
        blur_sigma: Range of the blending's sigma, pixels.
        rg_prob: Probability of scaling the R and G channels (authors' code: 0.3; paper: none).
        rg_scales: Factors R and G are each drawn from.
        sv_choices: When non-empty, the S and V scaling draws one factor from these values
            (the same for S and V; authors' code: {0.5, 2}) instead of ``sv_scale``.
    """

    hsv_prob: float = 0.5
    sv_scale: tuple[float, float] = (0.5, 2.0)
    affine_prob: float = 0.8
    scale: tuple[float, float] = (0.5, 1.0)
    translate: float = 16.0
    rotate: float = 180.0
    shear: float = 16.0
    blur_prob: float = 1.0
    blur_sigma: tuple[float, float] = (0.0, 1.0)
    rg_prob: float = 0.0
    rg_scales: tuple[float, ...] = (1.0, 1.5)
    sv_choices: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if any(not v > 0 for v in self.sv_choices):
            raise InvalidArgumentError(f"sv_choices {self.sv_choices} must be positive factors")
        for name in ("hsv_prob", "affine_prob", "blur_prob", "rg_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise InvalidArgumentError(f"{name} {getattr(self, name)} must be a probability in [0, 1]")
        for name, low in (("sv_scale", 1e-3), ("scale", 1e-3), ("blur_sigma", 0.0)):
            lo, hi = getattr(self, name)
            if not low <= lo <= hi:
                raise InvalidArgumentError(f"{name} {getattr(self, name)} must be a range (lo <= hi) above {low}")
        if self.translate < 0 or self.rotate < 0 or not 0 <= self.shear < 90 or not self.rg_scales:
            raise InvalidArgumentError(f"translate {self.translate}, rotate {self.rotate} must be >= 0, shear "
                                       f"{self.shear} in [0, 90) and rg_scales {self.rg_scales} non-empty")

    @classmethod
    def authors_code(cls) -> AugmentConfig:
        """The authors' code's steps: R/G x{1, 1.5} and S, V x{0.5, 2} at p 0.3, blur 0.3, affine 0.8."""
        return cls(hsv_prob=0.3, rg_prob=0.3, blur_prob=0.3, affine_prob=0.8, sv_choices=(0.5, 2.0))

    @classmethod
    def none(cls) -> AugmentConfig:
        """No augmentation at all (each cut-out pasted at its base scale, hard-edged)."""
        return cls(hsv_prob=0.0, affine_prob=0.0, blur_prob=0.0, rg_prob=0.0, translate=0.0)


@dataclass(frozen=True)
class SynthConfig:
    """What a synthetic image looks like.

    Attributes:
        width: Image width, pixels.
        height: Image height, pixels.
        max_objects: Most pastes per image (each image draws its count uniformly from
            ``min_objects..max_objects``).
        min_objects: Fewest pastes per image (before dropping fully hidden ones).
        coverage_limit: Stop pasting once the pastes cover this share of the bin region.
        object_area: Resize every cut-out to this many pixels before augmentation; None: the
            metric scale of the sim's top view, for items that record one (rendered items).
        fallback_area: Area used for items without a metric scale (photos) when ``object_area``
            is None, pixels (about a mid-sized object in the 320x240 top view).
        pile_height: Height above the bin floor at which item views are matched in scale, m.
        image_affine: Also transform the whole stacked image (authors' code; off by default).
        image_scale: Range of the whole-image affine's scale.
        image_prob: Probability of the whole-image steps when ``image_affine`` is on (authors: 0.8).
        image_color: With the whole-image steps, also apply the colour steps of ``augment``
            (R/G and S/V scaling) to the whole image, background included (authors' code).
        stack_until_coverage: Paste until ``coverage_limit`` or ``max_objects`` instead of
            drawing a count up front (the authors' code; off by default).
        augment: Per-object augmentation.
        camera: Camera of the empty-bin background.
    """

    width: int = 320
    height: int = 240
    max_objects: int = 16
    min_objects: int = 1
    coverage_limit: float = 0.9
    object_area: float | None = None
    fallback_area: float = 3000.0
    pile_height: float = 0.03
    image_affine: bool = False
    image_scale: tuple[float, float] = (0.5, 2.0)
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    camera: str = "top"
    image_prob: float = 1.0
    image_color: bool = False
    stack_until_coverage: bool = False

    @classmethod
    def authors_code(cls, **changes: Any) -> SynthConfig:
        """The authors' code's synthesis (``--authors-augmentation``): stack until 90 % coverage
        or 16 objects, their per-object steps, whole-image colour and affine at p 0.8."""
        values: dict[str, Any] = dict(augment=AugmentConfig.authors_code(), image_affine=True, image_prob=0.8,
                                      image_color=True, stack_until_coverage=True)
        values.update(changes)
        return cls(**values)

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16:
            raise InvalidArgumentError(f"image size {self.width}x{self.height} must be at least 16x16")
        if not 1 <= self.min_objects <= self.max_objects:
            raise InvalidArgumentError(f"need 1 <= min_objects ({self.min_objects}) <= max_objects "
                                       f"({self.max_objects})")
        if not 0.0 < self.coverage_limit <= 1.0:
            raise InvalidArgumentError(f"coverage_limit {self.coverage_limit} must be in (0, 1]")
        if (self.object_area is not None and not self.object_area > 0) or not self.fallback_area > 0:
            raise InvalidArgumentError(f"object_area {self.object_area} and fallback_area {self.fallback_area} "
                                       "must be positive pixel areas")
        lo, hi = self.image_scale
        if not 0 < lo <= hi:
            raise InvalidArgumentError(f"image_scale {self.image_scale} must be a positive range")
        if not 0.0 <= self.image_prob <= 1.0:
            raise InvalidArgumentError(f"image_prob {self.image_prob} must be a probability in [0, 1]")


# --- the background ----------------------------------------------------------------------------


@dataclass(frozen=True)
class BinView:
    """The empty source bin seen by the synthesis camera.

    Attributes:
        rgb: (H, W, 3) uint8 image of the empty bin.
        region: (H, W) bool, the bin's interior floor as seen by the camera.
        px_per_m: Pixels per metre at ``pile_height`` above the bin floor, at the bin's centre.
    """

    rgb: np.ndarray
    region: np.ndarray
    px_per_m: float


def render_empty_bin(width: int = 320, height: int = 240, *, layout: WorkspaceLayout | None = None,
                     camera: str = "top", pile_height: float = 0.03) -> BinView:
    """Render the workspace with no objects and find the source bin's region in the image."""
    from pilepick.sim.render import SceneRenderer  # deferred: loads the OpenGL stack
    from pilepick.sim.scene import OFFSCREEN_SIZE, build_spec, compile_scene

    layout = layout or WorkspaceLayout()
    offscreen = (max(OFFSCREEN_SIZE[0], width), max(OFFSCREEN_SIZE[1], height))
    spec = build_spec([], layout, offscreen_size=offscreen)
    scene = compile_scene(spec, [], layout)
    with SceneRenderer(scene, width, height) as renderer:
        rgb = renderer.rgb(camera)
        cam = renderer.camera(camera)
    box = layout.source_bin
    (cx, cy), (lx, ly) = box.center, box.inner_size
    corners = np.array([[cx + sx * lx / 2, cy + sy * ly / 2, box.floor_z]
                        for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    rows_cols = cam.world_to_pixel(corners)
    polygon = np.round(rows_cols[:, ::-1] + 0.5).astype(np.int32)  # (x = col, y = row), pixel edges
    region = np.zeros((height, width), np.uint8)
    cv2.fillPoly(region, [polygon], 1)
    centre = np.array([cx, cy, box.floor_z + pile_height])
    depth = float((centre - cam.position) @ cam.rotation[:, 2])
    return BinView(rgb=rgb, region=region.astype(bool), px_per_m=float(cam.K[0, 0]) / depth)


# --- synthetic images --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False, kw_only=True)
class SynthInstance(Instance):
    """One pasted object of a synthetic image: an :class:`~pilepick.core.instance.Instance`
    (``amodal``, the whole pasted mask, is derived) with where it came from.

    Attributes:
        class_id: Its class.
        visible: (H, W) bool, where it is the top paste.
        occluded: (H, W) bool, the part of its pasted mask covered by later pastes.
        name: Its class name (keyword-only).
        view: Which instance image of its class was pasted (keyword-only).
        paste_index: Its place in the paste order, 0 = first = bottom (keyword-only).
    """

    name: str
    view: int
    paste_index: int


@dataclass
class SynthImage:
    """A synthetic pile image and its instances (bottom to top; fully hidden ones dropped).

    Attributes:
        rgb: (H, W, 3) uint8.
        instances: The instances with at least one visible pixel, in paste order.
        num_pasted: How many objects were pasted (hidden ones included).
        coverage: Share of the bin region the pastes cover.
    """

    rgb: np.ndarray
    instances: list[SynthInstance]
    num_pasted: int
    coverage: float


@dataclass
class _Cutout:
    """An instance image cut to its mask's box: (h, w, 3) uint8 RGB, (h, w) bool mask, base scale."""

    class_id: int
    name: str
    view: int
    rgb: np.ndarray
    mask: np.ndarray
    base_scale: float


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


class Synthesizer:
    """Makes synthetic pile images from an item set onto the empty-bin background.

    Args:
        items: Instance images and masks (:func:`pilepick.data.items.render_items` or
            :func:`~pilepick.data.items.read_items`).
        config: Image settings.
        background: The empty bin; rendered with the sim (``config`` size and camera) when None.

    Holds only NumPy arrays after construction, so it can be pickled into DataLoader workers.
    """

    def __init__(self, items: ItemSet, config: SynthConfig | None = None, background: BinView | None = None) -> None:
        self.config = config or SynthConfig()
        cfg = self.config
        if background is None:
            background = render_empty_bin(cfg.width, cfg.height, camera=cfg.camera, pile_height=cfg.pile_height)
        if background.rgb.shape != (cfg.height, cfg.width, 3) or background.region.shape != (cfg.height, cfg.width):
            raise InvalidArgumentError(f"background is {background.rgb.shape[1]}x{background.rgb.shape[0]}, "
                                       f"expected the config's {cfg.width}x{cfg.height}")
        if not background.region.any():
            raise InvalidArgumentError("the background's bin region is empty")
        self.background = background
        self.categories = items.categories
        self._cutouts: list[list[_Cutout]] = []
        for obj in items.objects:
            cuts = [c for v, view in enumerate(obj.views) if (c := self._cutout(obj, v, view)) is not None]
            if cuts:
                self._cutouts.append(cuts)
        if not self._cutouts:
            raise InvalidArgumentError("the item set has no view with a non-empty mask")
        self._region_area = int(background.region.sum())
        self._bg = background.rgb.astype(np.float32)

    def _cutout(self, obj: Any, v: int, view: Any) -> _Cutout | None:
        mask = np.asarray(view.mask, dtype=bool)
        rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
        if rows.size == 0:
            return None
        r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
        cut_mask = mask[r0:r1, c0:c1]
        cfg = self.config
        if cfg.object_area is not None:
            scale = math.sqrt(cfg.object_area / cut_mask.sum())
        elif view.px_per_m is not None:
            scale = self.background.px_per_m / view.px_per_m
        else:
            scale = math.sqrt(cfg.fallback_area / cut_mask.sum())
        rgb = np.where(cut_mask[..., None], view.rgb[r0:r1, c0:c1], 0).astype(np.uint8)
        return _Cutout(obj.class_id, obj.name, v, rgb, cut_mask, scale)

    # --- one object --------------------------------------------------------------------------

    def augment(self, cut: _Cutout, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                       np.ndarray]:
        """Augment one cut-out.

        Returns:
            premultiplied (h, w, 3) float32 colour (colour times alpha), (h, w) float32 alpha in
            [0, 1], (h, w) bool hard mask (the ground truth: the transformed mask at 0.5), and
            (2,) float (dx, dy) shift of the paste position, pixels.
        """
        aug = self.config.augment
        rgb = self._colour(cut.rgb, rng)
        alpha = cut.mask.astype(np.float32)
        premult = rgb.astype(np.float32) * alpha[..., None]
        scale, angle, shear, shift = 1.0, 0.0, 0.0, np.zeros(2)
        if rng.random() < aug.affine_prob:
            scale = float(rng.uniform(*aug.scale))
            shift = rng.uniform(-aug.translate, aug.translate, 2)
            angle = math.radians(rng.uniform(-aug.rotate, aug.rotate))
            shear = math.radians(rng.uniform(-aug.shear, aug.shear))
        premult, alpha = _resize(premult, alpha, cut.base_scale * scale)
        premult, alpha = _rotate_shear(premult, alpha, angle, shear)
        hard = alpha >= 0.5
        if rng.random() < aug.blur_prob:
            sigma = float(rng.uniform(*aug.blur_sigma))
            if sigma > 0.05:  # below, the kernel is a single tap
                premult = cv2.GaussianBlur(premult, (0, 0), sigma)
                alpha = cv2.GaussianBlur(alpha, (0, 0), sigma)
        return premult, alpha, hard, shift

    def _colour(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The colour steps of ``config.augment`` on an ``(h, w, 3) uint8`` image."""
        aug = self.config.augment
        if rng.random() < aug.rg_prob:
            factors = np.array([rng.choice(aug.rg_scales), rng.choice(aug.rg_scales), 1.0], np.float32)
            rgb = np.clip(rgb * factors, 0, 255).astype(np.uint8)
        if rng.random() < aug.hsv_prob:
            hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV).astype(np.float32)
            if aug.sv_choices:
                factor = float(rng.choice(aug.sv_choices))
                hsv[..., 1:] *= factor
            else:
                hsv[..., 1] *= _log_uniform(rng, *aug.sv_scale)
                hsv[..., 2] *= _log_uniform(rng, *aug.sv_scale)
            rgb = cv2.cvtColor(np.clip(hsv, 0, 255).astype(np.uint8), cv2.COLOR_HSV2RGB)
        return rgb

    # --- one image ---------------------------------------------------------------------------

    def generate(self, rng: np.random.Generator) -> SynthImage:
        """One synthetic image drawn with ``rng``."""
        cfg = self.config
        h, w = cfg.height, cfg.width
        region = self.background.region
        canvas = self._bg.copy()
        top = np.full((h, w), -1, dtype=np.int32)
        covered = np.zeros((h, w), dtype=bool)
        pasted: list[tuple[_Cutout, np.ndarray]] = []
        count = cfg.max_objects if cfg.stack_until_coverage else int(rng.integers(cfg.min_objects,
                                                                                   cfg.max_objects + 1))
        order: list[int] = []
        coverage = 0.0
        while len(pasted) < count and coverage < cfg.coverage_limit:
            if not order:
                order = list(rng.permutation(len(self._cutouts)))
            views = self._cutouts[order.pop(0)]
            cut = views[int(rng.integers(len(views)))]
            premult, alpha, hard, shift = self.augment(cut, rng)
            free = np.flatnonzero(region & ~covered)
            centre = int(rng.choice(free)) if free.size else int(rng.choice(np.flatnonzero(region)))
            cy, cx = divmod(centre, w)
            y0 = int(round(cy + shift[1])) - hard.shape[0] // 2
            x0 = int(round(cx + shift[0])) - hard.shape[1] // 2
            amodal = _paste(canvas, top, len(pasted), premult, alpha, hard, y0, x0)
            pasted.append((cut, amodal))
            covered |= amodal
            coverage = int(np.count_nonzero(covered & region)) / self._region_area
        amodals = [a for _, a in pasted]
        whole = cfg.image_affine and (cfg.image_prob >= 1.0 or rng.random() < cfg.image_prob)
        if whole:
            canvas, top, amodals = self._image_affine(rng, canvas, top, amodals)
        rgb = np.clip(np.rint(canvas), 0, 255).astype(np.uint8)
        if whole and cfg.image_color:
            rgb = self._colour(rgb, rng)
        instances = []
        for k, ((cut, _), amodal) in enumerate(zip(pasted, amodals)):
            visible = top == k
            if visible.any():
                instances.append(SynthInstance(cut.class_id, visible, amodal & ~visible,
                                               name=cut.name, view=cut.view, paste_index=k))
        return SynthImage(rgb=rgb, instances=instances, num_pasted=len(pasted), coverage=coverage)

    def image(self, seed: int, index: int) -> SynthImage:
        """Image ``index`` of the stream with seed ``seed``: ``generate(default_rng([seed, index]))``."""
        return self.generate(np.random.default_rng([seed, index]))

    def _image_affine(self, rng: np.random.Generator, canvas: np.ndarray, top: np.ndarray,
                      amodals: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
        """The authors' whole-image affine: a random scale about the image centre (black outside)."""
        h, w = top.shape
        m = cv2.getRotationMatrix2D((w / 2, h / 2), 0.0, float(rng.uniform(*self.config.image_scale)))
        canvas = cv2.warpAffine(canvas, m, (w, h), flags=cv2.INTER_LINEAR, borderValue=(0, 0, 0))
        # The label map and the masks are gathered through one nearest-neighbour source map, so
        # that visible stays inside amodal (cv2's nearest differs between dtypes at half pixels).
        inv = cv2.invertAffineTransform(m)
        ys, xs = np.mgrid[0:h, 0:w]
        sx = np.rint(inv[0, 0] * xs + inv[0, 1] * ys + inv[0, 2]).astype(np.int64)
        sy = np.rint(inv[1, 0] * xs + inv[1, 1] * ys + inv[1, 2]).astype(np.int64)
        inside = (sx >= 0) & (sx < w) & (sy >= 0) & (sy < h)
        src = (sy[inside], sx[inside])

        def gather(image: np.ndarray, fill: int | bool) -> np.ndarray:
            out = np.full((h, w), fill, dtype=image.dtype)
            out[inside] = image[src]
            return out

        return canvas, gather(top, -1), [gather(a, False) for a in amodals]

    # --- records -----------------------------------------------------------------------------

    def to_record(self, image: SynthImage, file_name: str = "", image_id: int | None = None,
                  first_id: int = 1, extra: dict[str, Any] | None = None) -> ImageRecord:
        """The :class:`ImageRecord` of a synthetic image (ids ``first_id + position``, no depth).

        ``occluded_by`` comes from :func:`pilepick.sim.occlusion.occlusion_status`, as for sim piles.
        """
        h, w = image.rgb.shape[:2]
        n = len(image.instances)
        visible = np.stack([i.visible for i in image.instances]) if n else np.zeros((0, h, w), bool)
        occluded = np.stack([i.occluded for i in image.instances]) if n else np.zeros((0, h, w), bool)
        status = occlusion_status(visible, occluded)
        records = [InstanceRecord(
            inst.class_id, inst.visible, inst.occluded, id=first_id + pos,
            occluded_by=[first_id + j for j in status.occluders(pos)],
            extra={"item": inst.name, "view": inst.view, "paste_index": inst.paste_index})
            for pos, inst in enumerate(image.instances)]
        return ImageRecord(file_name=file_name, width=w, height=h, instances=records, id=image_id, depth_file=None,
                           extra={"num_pasted": image.num_pasted, "coverage": round(image.coverage, 6),
                                  **(extra or {})})


def _resize(premult: np.ndarray, alpha: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    h, w = alpha.shape
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    if size == (w, h):
        return premult, alpha
    interp = cv2.INTER_AREA if scale < 1.0 else cv2.INTER_LINEAR
    return cv2.resize(premult, size, interpolation=interp), cv2.resize(alpha, size, interpolation=interp)


def _rotate_shear(premult: np.ndarray, alpha: np.ndarray, angle: float,
                  shear: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotate by ``angle`` and shear by ``shear`` (radians) about the centre, onto a canvas that
    holds the whole result plus a margin of ``_PAD`` pixels."""
    h, w = alpha.shape
    c, s = math.cos(angle), math.sin(angle)
    a = np.array([[c, -s], [s, c]]) @ np.array([[1.0, math.tan(shear)], [0.0, 1.0]])
    corners = np.array([[0, 0], [w, 0], [0, h], [w, h]], float) - [w / 2, h / 2]
    ext = np.abs(corners @ a.T).max(axis=0)
    out_w, out_h = int(math.ceil(2 * ext[0])) + 2 * _PAD, int(math.ceil(2 * ext[1])) + 2 * _PAD
    # Pixel centres sit at +0.5; map the input's centre onto the output's centre.
    offset = np.array([out_w / 2, out_h / 2]) - a @ np.array([w / 2, h / 2]) + (a @ [0.5, 0.5] - 0.5)
    m = np.hstack([a, offset[:, None]]).astype(np.float64)
    flags = cv2.INTER_LINEAR
    return (cv2.warpAffine(premult, m, (out_w, out_h), flags=flags, borderValue=(0, 0, 0)),
            cv2.warpAffine(alpha, m, (out_w, out_h), flags=flags, borderValue=0))


def _paste(canvas: np.ndarray, top: np.ndarray, k: int, premult: np.ndarray, alpha: np.ndarray,
           hard: np.ndarray, y0: int, x0: int) -> np.ndarray:
    """Composite a cut-out with its top-left corner at (y0, x0); returns its (H, W) bool amodal mask."""
    h, w = top.shape
    ph, pw = hard.shape
    ya, yb, xa, xb = max(0, y0), min(h, y0 + ph), max(0, x0), min(w, x0 + pw)
    amodal = np.zeros((h, w), dtype=bool)
    if ya >= yb or xa >= xb:
        return amodal
    src = (slice(ya - y0, yb - y0), slice(xa - x0, xb - x0))
    dst = (slice(ya, yb), slice(xa, xb))
    a = alpha[src][..., None]
    canvas[dst] = premult[src] + (1.0 - a) * canvas[dst]
    hard_here = hard[src]
    top[dst][hard_here] = k
    amodal[dst] = hard_here
    return amodal


# --- datasets on disk --------------------------------------------------------------------------


@dataclass
class SynthDatasetSummary:
    """Result of :func:`build_synth_dataset` (``wall_time`` in s, not written to the dataset)."""

    out_dir: Path
    num_images: int
    num_instances: int
    wall_time: float


def build_synth_dataset(out_dir: Path | str, num_images: int, items: ItemSet, config: SynthConfig | None = None, *,
                        seed: int = 0, synthesizer: Synthesizer | None = None, overwrite: bool = False,
                        progress: bool = True) -> SynthDatasetSummary:
    """Write ``num_images`` synthetic images as ``DIR/annotations.json`` + ``DIR/images/NNNNNN.png``.

    Image ``i`` is :meth:`Synthesizer.image` ``(seed, i)``, so the files are byte-identical for the
    same items, config and seed. ``DIR/dataset.json`` records the seed, config and item source.
    ``synthesizer`` (built from ``items`` and ``config`` when None) lets a caller reuse one, or
    give its own background; its config then replaces ``config``.
    """
    from pilepick.data.sim_dataset import DATASET_FILE

    t0 = time.perf_counter()
    if isinstance(num_images, bool) or not isinstance(num_images, int) or num_images < 1:
        raise InvalidArgumentError(f"num_images {num_images!r} must be an int >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InvalidArgumentError(f"seed {seed!r} must be a non-negative int")
    out = Path(out_dir)
    if (out / "annotations.json").exists() or (out / DATASET_FILE).exists():
        if not overwrite:
            raise InvalidArgumentError(f"{out} already holds a dataset; choose another folder or pass "
                                       "overwrite=True (--overwrite)")
        if (out / "images").is_dir():
            shutil.rmtree(out / "images")
    synth = synthesizer or Synthesizer(items, config)
    records = []
    next_id = 1
    for i in tqdm(range(num_images), desc="synthetic images", unit="image", disable=not progress):
        image = synth.image(seed, i)
        name = f"images/{i:06d}.png"
        write_rgb(out / name, image.rgb)
        records.append(synth.to_record(image, name, image_id=i + 1, first_id=next_id,
                                       extra={"seed": seed, "index": i}))
        next_id += len(image.instances)
    categories: list[Category] = synth.categories
    info = {"description": "pilepick synthetic piles", "kind": "synth", "seed": seed,
            "config": asdict(synth.config), "items": items.info}
    write_annotations(out / "annotations.json", AnnotationSet(images=records, categories=categories, info=info))
    meta = {"kind": "synth", "version": 1, "seed": seed, "num_images": num_images, "annotations": "annotations.json",
            "config": asdict(synth.config), "items": items.info, "categories": [asdict(c) for c in categories]}
    atomic_write_bytes(out / DATASET_FILE, json.dumps(meta, indent=1).encode("utf-8"))
    return SynthDatasetSummary(out_dir=out, num_images=num_images, num_instances=next_id - 1,
                               wall_time=time.perf_counter() - t0)
