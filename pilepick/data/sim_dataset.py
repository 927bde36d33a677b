"""The annotated dataset (the paper's human-annotated videos, simulated): piles with exact masks.

Each *scene* is one physics pile. Like the paper's videos, in which a pile is cleared from the top
while a fixed camera records it, a scene may be a sequence of frames: after each frame the
highest object that nobody occludes is taken out (parked), the rest settles, and the next frame
shows the remaining objects.

Splits are by pile: a pile (seed) belongs to exactly one of ``train``, ``val``, ``test``. Pile
seeds of the train and val splits are drawn from ``[0, TEST_SEED_BASE)`` and those of the test
split from ``[TEST_SEED_BASE, 2 * TEST_SEED_BASE)``, so a test pile never equals a training pile
of any dataset built by this module, whatever its seed. The seeds are recorded in
``dataset.json`` and in the ``info`` of each split's annotation file.

Layout::

    DIR/dataset.json                           written last: the dataset is complete
    DIR/building.json                          while a build runs (or after it was killed)
    DIR/{train,val,test}/annotations.json      (pilepick.data.coco format)
    DIR/{train,val,test}/images/NNNNNN.png     RGB
    DIR/{train,val,test}/depth/NNNNNN.png      16-bit millimetres

A build writes ``building.json`` (its config) first and ``dataset.json`` last, then removes
``building.json``; :func:`check_complete` (called by :class:`pilepick.data.dataset.PileDataset`)
refuses a split of a dataset without ``dataset.json`` or with ``building.json``. A killed build
is finished with ``resume=True`` (``pilepick dataset sim --resume``): the splits whose annotation
file was written are kept, the others are built again, and the files are byte-identical to those
of an uninterrupted build.
"""

from __future__ import annotations

import functools
import json
import shutil
import time
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from pilepick.assets import Catalog, ObjectModel, load_catalog
from pilepick.core.io import atomic_write_bytes, write_depth, write_rgb
from pilepick.data.annotations import read_annotations, write_annotations
from pilepick.data.records import AnnotationSet, ImageRecord
from pilepick.data.scenes import categories_of, truth_to_record
from pilepick.core.errors import CorruptFileError, InvalidArgumentError, PileGenerationError
from pilepick.core.limits import MAX_SIM_IMAGES
from pilepick.sim.ground_truth import GroundTruth, render_ground_truth
from pilepick.sim.layout import WorkspaceLayout
from pilepick.sim.pile import Pile, make_pile, settle
from pilepick.sim.render import SceneRenderer
from pilepick.sim.scene import OFFSCREEN_SIZE, Scene, build_spec, compile_scene

__all__ = [
    "BUILD_FILE",
    "DATASET_FILE",
    "SPLITS",
    "TEST_SEED_BASE",
    "SimDatasetConfig",
    "SimDatasetSummary",
    "SplitSummary",
    "build_sim_dataset",
    "check_complete",
    "split_seeds",
]

SPLITS = ("train", "val", "test")
DATASET_FILE = "dataset.json"
BUILD_FILE = "building.json"
#: Test piles have seeds in [TEST_SEED_BASE, 2 * TEST_SEED_BASE); all others below it.
TEST_SEED_BASE = 1_000_000_000


@dataclass(frozen=True)
class SimDatasetConfig:
    """What :func:`build_sim_dataset` builds.

    Attributes:
        num_scenes: Piles in all splits together.
        frames_per_scene: Frames per pile; frame k shows the pile with k objects removed from
            the top (fewer frames when the pile runs out of objects).
        num_objects: Objects per pile.
        width: Image width, pixels (at most :data:`~pilepick.sim.scene.OFFSCREEN_SIZE`'s 640, as
            for the env).
        height: Image height, pixels (at most 480).
        seed: Seed of the pile seeds (and so of everything).
        val_fraction: Share of the piles in the val split.
        test_fraction: Share of the piles in the test split.
        camera: Camera name.
        write_depth: Write depth images.
        allow_duplicates: Whether a class may appear more than once in a pile (so that a set
            with fewer classes than ``num_objects`` can fill one).

    ``num_scenes x frames_per_scene`` is at most :data:`~pilepick.core.limits.MAX_SIM_IMAGES`.
    """

    num_scenes: int = 10
    frames_per_scene: int = 1
    num_objects: int = 10
    width: int = 320
    height: int = 240
    seed: int = 0
    val_fraction: float = 0.1
    test_fraction: float = 0.1
    camera: str = "top"
    write_depth: bool = True
    allow_duplicates: bool = False

    def __post_init__(self) -> None:
        for name in ("num_scenes", "frames_per_scene", "num_objects", "width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InvalidArgumentError(f"{name} {value!r} must be an int >= 1")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InvalidArgumentError(f"seed {self.seed!r} must be a non-negative int")
        if self.width > OFFSCREEN_SIZE[0] or self.height > OFFSCREEN_SIZE[1]:
            raise InvalidArgumentError(f"image size {self.width}x{self.height} must be at most {OFFSCREEN_SIZE[0]}x"
                                       f"{OFFSCREEN_SIZE[1]} (the scene's offscreen buffer, as for every env)")
        images = self.num_scenes * self.frames_per_scene
        if images > MAX_SIM_IMAGES:
            raise InvalidArgumentError(
                f"num_scenes {self.num_scenes} x frames_per_scene {self.frames_per_scene} = {images} images must be "
                f"at most {MAX_SIM_IMAGES:,}: a split's annotations are kept in memory until its annotations.json "
                "is written (about 11 KB an image); build several datasets with other seeds and train on them "
                "together (pilepick train --data A B)")
        fractions = (self.val_fraction, self.test_fraction)
        if not all(0.0 <= f < 1.0 for f in fractions) or sum(fractions) >= 1.0:
            raise InvalidArgumentError(f"val_fraction {self.val_fraction} and test_fraction {self.test_fraction} "
                                       "must be in [0, 1) with a sum below 1")


@dataclass
class SplitSummary:
    """What was written for one split.

    Attributes:
        pile_seeds: Seeds of the piles written, in order.
        skipped_seeds: Seeds whose pile could not be generated (left out).
        num_images: Frames written.
        num_instances: Annotations written.
    """

    pile_seeds: list[int] = field(default_factory=list)
    skipped_seeds: list[int] = field(default_factory=list)
    num_images: int = 0
    num_instances: int = 0


@dataclass
class SimDatasetSummary:
    """Result of :func:`build_sim_dataset`.

    Attributes:
        out_dir: The dataset folder.
        splits: Per split name, what was written.
        wall_time: Seconds taken (not deterministic, not written to the dataset).
    """

    out_dir: Path
    splits: dict[str, SplitSummary]
    wall_time: float

    @property
    def num_scenes(self) -> int:
        return sum(len(s.pile_seeds) for s in self.splits.values())

    @property
    def num_images(self) -> int:
        return sum(s.num_images for s in self.splits.values())


def split_sizes(num_scenes: int, val_fraction: float, test_fraction: float) -> dict[str, int]:
    """Piles per split: rounded shares, with at least one val and test pile once there are 3 piles."""
    sizes = {}
    for name, fraction in (("val", val_fraction), ("test", test_fraction)):
        n = round(num_scenes * fraction)
        sizes[name] = max(n, 1) if fraction > 0 and num_scenes >= 3 else n
    sizes["train"] = num_scenes - sizes["val"] - sizes["test"]
    if sizes["train"] < 1:
        raise InvalidArgumentError(f"{num_scenes} scenes leave no training pile with val_fraction "
                                   f"{val_fraction} and test_fraction {test_fraction}")
    return {name: sizes[name] for name in SPLITS}


def split_seeds(config: SimDatasetConfig) -> dict[str, list[int]]:
    """Pile seeds per split, unique; test seeds in ``[TEST_SEED_BASE, 2 * TEST_SEED_BASE)``."""
    sizes = split_sizes(config.num_scenes, config.val_fraction, config.test_fraction)
    rng = np.random.default_rng(config.seed)
    # Extra seeds go at the end of each draw to replace piles that cannot be generated.
    trainval = rng.choice(TEST_SEED_BASE, size=sizes["train"] + sizes["val"], replace=False)
    test = TEST_SEED_BASE + rng.choice(TEST_SEED_BASE, size=sizes["test"], replace=False)
    return {"train": [int(s) for s in trainval[:sizes["train"]]],
            "val": [int(s) for s in trainval[sizes["train"]:]],
            "test": [int(s) for s in test]}


class RenderPool:
    """One renderer for the piles of a catalog, reused from pile to pile.

    A new renderer costs about 0.1 s (OpenGL context and uploads), more than building and settling
    a pile. The pool holds a scene with one body per class (more when a pile repeats a class);
    to render a pile it copies the pile's object poses onto those bodies and parks the rest, so
    the images and masks are the ones the pile's own scene would give.
    """

    def __init__(self, catalog: Sequence[ObjectModel], layout: WorkspaceLayout, width: int, height: int) -> None:
        self._catalog = list(catalog)
        self._layout = layout
        self._size = (width, height)
        self._copies = 1
        self._build()

    def _build(self) -> None:
        objects = [m for _ in range(self._copies) for m in self._catalog]
        width, height = self._size
        offscreen = (max(OFFSCREEN_SIZE[0], width), max(OFFSCREEN_SIZE[1], height))
        spec = build_spec(objects, self._layout, offscreen_size=offscreen)
        self.scene: Scene = compile_scene(spec, objects, self._layout)
        self._slots: dict[int, list[int]] = {}
        for k, obj in enumerate(objects):
            self._slots.setdefault(obj.class_id, []).append(k)
        self.renderer = SceneRenderer(self.scene, width, height)

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> RenderPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def render(self, pile_scene: Scene, indices: Sequence[int], camera: str = "top") -> GroundTruth:
        """Ground truth of instances ``indices`` of ``pile_scene``, indexed as in ``pile_scene``."""
        classes = [pile_scene.instances[i].class_id for i in indices]
        unknown = sorted({c for c in classes if c not in self._slots})
        if unknown:
            raise InvalidArgumentError(f"class ids {unknown} of the pile are not in the render pool's catalog")
        most = max((classes.count(c) for c in set(classes)), default=0)
        if most > self._copies:
            self.close()
            self._copies = most
            self._build()
        pool = self.scene
        for k in range(len(pool.instances)):
            pool.park_object(k)
        used: dict[int, int] = {}
        slots = []
        for i, c in zip(indices, classes):
            slot = self._slots[c][used.get(c, 0)]
            used[c] = used.get(c, 0) + 1
            pool.set_object_pose(slot, pile_scene.object_pose(i))
            slots.append(slot)
        pool.wake()  # forward pass with sleeping off: kinematics and contacts of the copied poses
        gt = render_ground_truth(self.renderer, camera, slots)
        return replace(gt, instances=tuple(replace(inst, index=int(i)) for inst, i in zip(gt.instances, indices)))


def top_object(gt: GroundTruth) -> int:
    """Scene index of the object to take out next: the highest one that nobody occludes.

    Objects in view are preferred; when every object is occluded (a cycle), the highest overall.
    """
    top = gt.occlusion.top_level()
    in_view = [p for p in top if gt.instances[p].amodal.any()]
    candidates = in_view or top or list(range(len(gt.instances)))
    best = max(candidates, key=lambda p: (float(gt.instances[p].pose[2]), -p))
    return gt.instances[best].index


def _scene_frames(pool: RenderPool, pile: Pile, config: SimDatasetConfig) -> list[tuple[GroundTruth, list[int]]]:
    """The frames of one pile: (ground truth, scene indices removed before it)."""
    scene = pile.scene
    remaining = list(range(len(scene.instances)))
    removed: list[int] = []
    frames = []
    for frame in range(config.frames_per_scene):
        gt = pool.render(scene, remaining, config.camera)
        frames.append((gt, list(removed)))
        if frame == config.frames_per_scene - 1 or len(remaining) <= 1:
            break
        pick = top_object(gt)
        scene.park_object(pick)  # also wakes the pile, so the rest can move
        remaining.remove(pick)
        removed.append(pick)
        settled, _ = settle(scene, pile.config)
        if not settled:
            warnings.warn(f"pile seed {pile.seed}: the pile did not settle after removing object {pick}; "
                          f"its sequence stops after {len(frames)} frame(s)", RuntimeWarning, stacklevel=3)
            break
    return frames


def check_complete(annotations_json: Path | str) -> None:
    """Raise unless the sim split with this annotation file belongs to a completely built dataset.

    Raises:
        CorruptFileError: the dataset folder has no ``dataset.json``, or a ``building.json``
            (a build was killed before the end: finish it with ``--resume``).
    """
    folder = Path(annotations_json).parent.parent
    if (folder / BUILD_FILE).exists() or not (folder / DATASET_FILE).is_file():
        raise CorruptFileError(f"{str(folder)!r} is an incomplete sim dataset (no {DATASET_FILE}, or a "
                               f"{BUILD_FILE} of a build that did not finish): finish it with "
                               f"`pilepick dataset sim --resume` and the same options, or build it again")


@dataclass
class RenderedScene:
    """The frames of one pile, ready to write: (ground truth, scene indices removed before it) each.

    ``error`` is the :class:`PileGenerationError` message of a pile that could not be generated
    (no frames; the pile is skipped).
    """

    seed: int
    frames: list[tuple[GroundTruth, list[int]]]
    attempts: int = 0
    error: str | None = None


def render_scene(pool: RenderPool, seed: int, config: SimDatasetConfig, catalog: Catalog,
                 layout: WorkspaceLayout) -> RenderedScene:
    """Build pile ``seed`` and render its frames with ``pool``."""
    try:
        pile = make_pile(seed, config.num_objects, catalog=catalog, layout=layout,
                         allow_duplicates=config.allow_duplicates)
    except PileGenerationError as exc:
        return RenderedScene(seed=seed, frames=[], error=str(exc))
    return RenderedScene(seed=seed, frames=_scene_frames(pool, pile, config), attempts=pile.attempts)


class SceneWorker:
    """Builds and renders scenes with one :class:`RenderPool` for all (a worker's state)."""

    def __init__(self, catalog: Catalog, layout: WorkspaceLayout, config: SimDatasetConfig) -> None:
        self._args = (config, catalog, layout)
        self._pool = RenderPool(catalog, layout, config.width, config.height)

    def render(self, seed: int) -> RenderedScene:
        return render_scene(self._pool, seed, *self._args)

    def map(self, seeds: Sequence[int]) -> Iterator[RenderedScene]:
        """The scenes of ``seeds``, in order."""
        return map(self.render, seeds)

    def close(self) -> None:
        self._pool.close()

    def __enter__(self) -> SceneWorker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _check_backend(backend: str, workers: int | None, address: str | None) -> None:
    """InvalidArgumentError for an unknown backend, or workers / an address on the local one."""
    if backend not in ("local", "ray"):
        raise InvalidArgumentError(f"unknown backend {backend!r}; expected 'local' or 'ray'")
    if backend == "local" and (address is not None or workers is not None):
        raise InvalidArgumentError("workers (--workers) and address (--address) are only used by the ray backend "
                                   "(--backend ray); the local backend renders in this process")


def _scenes(backend: str, catalog: Catalog, layout: WorkspaceLayout, config: SimDatasetConfig,
            workers: int | None, address: str | None):  # -> SceneWorker | OrderedActorMap
    """The scene source of a backend: ``local`` renders here; ``ray`` on actors that each hold a
    :class:`SceneWorker` (Ray workers are fresh processes: no OpenGL context is inherited)."""
    _check_backend(backend, workers, address)
    if backend == "local":
        return SceneWorker(catalog, layout, config)
    from pilepick.core.cluster import OrderedActorMap

    return OrderedActorMap(functools.partial(SceneWorker, catalog, layout, config), "render", workers, address)


def _build_marker(config: SimDatasetConfig) -> bytes:
    """The bytes of ``building.json`` for ``config``."""
    return json.dumps({"config": asdict(config)}, indent=1).encode("utf-8")


def _check_out(out: Path, config: SimDatasetConfig, overwrite: bool, resume: bool) -> None:
    """Raise unless ``out`` may take a build (or, with ``resume``, holds a killed build of ``config``);
    writes nothing, so a refused build leaves ``out`` as it was."""
    if overwrite and resume:
        raise InvalidArgumentError("overwrite and resume exclude each other (--overwrite, --resume)")
    wanted = _build_marker(config)
    if resume:
        marker = out / BUILD_FILE
        if not marker.is_file():
            raise InvalidArgumentError(f"{out} has no {BUILD_FILE}: there is no killed build to resume "
                                       f"({'it is complete' if (out / DATASET_FILE).is_file() else 'nothing built'})")
        if marker.read_bytes() != wanted:
            raise InvalidArgumentError(f"{marker} was written by a build with another config; resume with the "
                                       f"same options: {json.loads(marker.read_bytes())['config']}")
        return
    existing = [p for p in (out / DATASET_FILE, out / BUILD_FILE, *(out / s for s in SPLITS)) if p.exists()]
    if existing and not overwrite:
        raise InvalidArgumentError(f"{out} already holds a dataset ({existing[0].name}); choose another folder, "
                                   "pass overwrite=True (--overwrite), or resume=True (--resume) to finish a killed "
                                   "build")


def _prepare(out: Path, config: SimDatasetConfig, resume: bool) -> None:
    """Make ``out`` (checked by :func:`_check_out`) ready for a new build and mark it as building;
    nothing to do for a resumed one."""
    if resume:
        return
    out.mkdir(parents=True, exist_ok=True)
    # First: an old dataset.json must not vouch for new splits.
    atomic_write_bytes(out / BUILD_FILE, _build_marker(config))
    (out / DATASET_FILE).unlink(missing_ok=True)
    for split in SPLITS:
        if (out / split).is_dir():
            shutil.rmtree(out / split)


def _finished_split(out: Path, split: str, config: SimDatasetConfig) -> SplitSummary | None:
    """The summary of a split that a killed build finished (its annotation file written), or None."""
    path = out / split / "annotations.json"
    if not path.is_file():
        return None
    annotations = read_annotations(path)
    if annotations.info.get("config") != asdict(config):
        return None
    return SplitSummary(pile_seeds=list(annotations.info["pile_seeds"]),
                        skipped_seeds=list(annotations.info["skipped_seeds"]), num_images=len(annotations.images),
                        num_instances=sum(len(r.instances) for r in annotations.images))


def build_sim_dataset(out_dir: Path | str, config: SimDatasetConfig | None = None, *,
                      catalog: Catalog | None = None, layout: WorkspaceLayout | None = None,
                      overwrite: bool = False, resume: bool = False, progress: bool = True,
                      backend: str = "local", workers: int | None = None,
                      address: str | None = None) -> SimDatasetSummary:
    """Render piles into ``out_dir`` as train/val/test splits (see the module docstring).

    Args:
        out_dir: Dataset folder; created if missing.
        config: What to build.
        catalog: Object catalog; the committed default when None.
        layout: Workspace geometry.
        overwrite: Replace an existing dataset in ``out_dir`` (its split folders are deleted).
        resume: Finish a killed build in ``out_dir`` (same config): keep its finished splits.
        progress: Show a tqdm progress bar.
        backend: ``local`` (this process) or ``ray`` (piles built and rendered as tasks on Ray
            actors, ``workers`` of them, at ``address``: see :mod:`pilepick.core.cluster`), then
            written here in seed order: the files are the same bytes.

    Deterministic: the same config and catalog give byte-identical files. A pile that cannot be
    generated (:class:`PileGenerationError`) is left out and listed as skipped.
    """
    t0 = time.perf_counter()
    config = config or SimDatasetConfig()
    catalog = catalog if catalog is not None else load_catalog()
    layout = layout or WorkspaceLayout()
    if config.num_objects > len(catalog) and not config.allow_duplicates:
        raise InvalidArgumentError(
            f"num_objects {config.num_objects} exceeds the {len(catalog)} classes of the catalog "
            "(allow duplicates: --allow-duplicates, allow_duplicates=True)")
    out = Path(out_dir)
    seeds = split_seeds(config)
    _check_backend(backend, workers, address)
    _check_out(out, config, overwrite, resume)
    categories = categories_of(catalog)
    summaries = {name: SplitSummary() for name in SPLITS}
    # The scene source first (it joins a Ray cluster, or makes a render context): a build refused
    # there leaves out_dir untouched, not marked as building.
    with _scenes(backend, catalog, layout, config, workers, address) as scenes:
        _prepare(out, config, resume)
        bar = tqdm(total=config.num_scenes, desc="sim scenes", unit="scene", disable=not progress)
        for split in SPLITS:
            finished = _finished_split(out, split, config) if resume else None
            if finished is not None:
                summaries[split] = finished
                bar.update(len(seeds[split]))
                continue
            summary = summaries[split]
            records: list[ImageRecord] = []
            next_id = 1
            for scene_index, scene in enumerate(scenes.map(seeds[split])):
                seed = scene.seed
                if scene.error is not None:
                    warnings.warn(f"skipping pile seed {seed}: {scene.error}", RuntimeWarning, stacklevel=2)
                    summary.skipped_seeds.append(seed)
                    bar.update()
                    continue
                summary.pile_seeds.append(seed)
                for frame, (gt, removed) in enumerate(scene.frames):
                    stem = f"{len(records):06d}.png"
                    depth_file = f"depth/{stem}" if config.write_depth else None
                    write_rgb(out / split / "images" / stem, gt.rgb)
                    if depth_file:
                        write_depth(out / split / depth_file, gt.depth)
                    record = truth_to_record(
                        gt, f"images/{stem}", depth_file, image_id=len(records) + 1, first_id=next_id,
                        extra={"split": split, "pile_seed": seed, "scene": scene_index, "frame": frame,
                               "removed": removed, "attempts": scene.attempts})
                    next_id += len(gt.instances)
                    summary.num_instances += len(record.instances)
                    records.append(record)
                bar.update()
            summary.num_images = len(records)
            write_annotations(out / split / "annotations.json", AnnotationSet(
                images=records, categories=categories, info=_info(config, split, summary)))
    bar.close()
    _write_dataset_file(out, config, summaries, categories)
    (out / BUILD_FILE).unlink()
    return SimDatasetSummary(out_dir=out, splits=summaries, wall_time=time.perf_counter() - t0)


def _info(config: SimDatasetConfig, split: str, summary: SplitSummary) -> dict[str, Any]:
    return {"description": "pilepick simulated piles", "kind": "sim", "split": split,
            "pile_seeds": summary.pile_seeds, "skipped_seeds": summary.skipped_seeds,
            "test_seed_range": [TEST_SEED_BASE, 2 * TEST_SEED_BASE], "config": asdict(config)}


def _write_dataset_file(out: Path, config: SimDatasetConfig, summaries: dict[str, SplitSummary],
                        categories: list) -> None:
    data = {
        "kind": "sim", "version": 1, "config": asdict(config),
        "test_seed_range": [TEST_SEED_BASE, 2 * TEST_SEED_BASE],
        "splits": {name: {"annotations": f"{name}/annotations.json", **asdict(s)} for name, s in summaries.items()},
        "categories": [asdict(c) for c in categories],
    }
    atomic_write_bytes(out / DATASET_FILE, json.dumps(data, indent=1).encode("utf-8"))
