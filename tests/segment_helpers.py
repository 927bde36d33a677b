"""Small synthetic scenes and a tiny model config shared by the segment tests."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from pilepick.segment.config import SegmenterConfig
from pilepick.core.instance import Instance
from pilepick.data.dataset import image_to_tensor
from pilepick.segment.model import target_from_masks

H, W = 64, 64
COLORS = np.array([[230, 40, 40], [40, 200, 60], [50, 80, 230]], np.uint8)


def tiny_config(variant: str = "relook", **overrides: object) -> SegmenterConfig:
    """ResNet-18 C4 at 1/8 width, 64x64 inputs, few proposals and RoIs."""
    values: dict[str, object] = dict(
        base_width=8, min_size=H, max_size=W, anchor_sizes=(16, 32, 64), rpn_hidden_channels=32,
        mask_channels=32, rois_per_image=32, rpn_pre_nms_train=300, rpn_post_nms_train=60,
        rpn_pre_nms_test=300, rpn_post_nms_test=30,
    )
    values.update(overrides)
    return SegmenterConfig.cpu(3, variant=variant, **values)  # type: ignore[arg-type]


@dataclass
class Scene:
    rgb: np.ndarray  # (H, W, 3) uint8
    class_ids: np.ndarray  # (N,) int64
    visible: np.ndarray  # (N, H, W) bool
    occluded: np.ndarray  # (N, H, W) bool

    def image(self) -> torch.Tensor:
        return image_to_tensor(self.rgb)

    def target(self) -> dict[str, torch.Tensor]:
        return target_from_masks(self.class_ids, self.visible, self.occluded)

    def gt(self) -> list[Instance]:
        return [Instance(int(c), v, o)
                for c, v, o in zip(self.class_ids, self.visible, self.occluded)]


def make_scene(rng: np.random.Generator, n: int = 3, h: int = H, w: int = W) -> Scene:
    """Coloured ellipses (colour = class) painted in order: later ones hide earlier ones."""
    rgb = np.full((h, w, 3), 90, np.uint8)
    yy, xx = np.mgrid[0:h, 0:w]
    owner = np.full((h, w), -1)
    amodal = np.zeros((n, h, w), bool)
    class_ids = np.arange(n, dtype=np.int64) % 3 + 1
    for i in range(n):
        ry, rx = rng.uniform(h / 8, h / 4), rng.uniform(w / 8, w / 4)
        cy, cx = rng.uniform(ry, h - ry), rng.uniform(rx, w - rx)
        amodal[i] = ((yy - cy) / ry) ** 2 + ((xx - cx) / rx) ** 2 <= 1
        owner[amodal[i]] = i
        rgb[amodal[i]] = COLORS[class_ids[i] - 1]
    visible = np.stack([owner == i for i in range(n)])
    return Scene(rgb, class_ids, visible, amodal & ~visible)


def two_scenes() -> list[Scene]:
    rng = np.random.default_rng(0)
    return [make_scene(rng) for _ in range(2)]


def write_dataset(folder, scenes: list[Scene]) -> None:
    """Write ``scenes`` as an annotations.json + PNG dataset folder (one reader/writer)."""
    from pathlib import Path

    from pilepick.core.io import write_rgb
    from pilepick.data.annotations import write_annotations
    from pilepick.data.records import AnnotationSet, Category, ImageRecord, InstanceRecord

    folder = Path(folder)
    (folder / "images").mkdir(parents=True, exist_ok=True)
    records = []
    for k, scene in enumerate(scenes):
        name = f"images/{k:03d}.png"
        write_rgb(folder / name, scene.rgb)
        instances = [InstanceRecord.from_amodal(int(c), v | o, v) for c, v, o in zip(scene.class_ids, scene.visible,
                                                                           scene.occluded)]
        records.append(ImageRecord(name, scene.rgb.shape[1], scene.rgb.shape[0], instances))
    categories = [Category(id=i, name=f"colour{i}") for i in (1, 2, 3)]
    write_annotations(folder / "annotations.json", AnnotationSet(images=records, categories=categories))


def write_splits(root, seed: int, train: int, val: int, writer=None):
    """``root/train`` and ``root/val`` of ``train`` and ``val`` seeded ellipse scenes (drawn in that
    order from one generator), written by ``writer`` (default :func:`write_dataset`); returns ``root``."""
    writer = write_dataset if writer is None else writer
    rng = np.random.default_rng(seed)
    writer(root / "train", [make_scene(rng) for _ in range(train)])
    writer(root / "val", [make_scene(rng) for _ in range(val)])
    return root
