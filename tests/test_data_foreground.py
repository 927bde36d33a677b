"""Tests for pilepick.data.foreground."""

from __future__ import annotations

import numpy as np
import pytest

from pilepick.assets import Catalog
from pilepick.core.io import read_mask, write_rgb
from pilepick.data.foreground import (CNNConfig, ThresholdConfig, clean_mask,
                                      extract_folder_masks, extract_masks, mask_iou, threshold_mask,
                                      train_foreground_cnn)
from pilepick.data.items import ItemsConfig, evaluate_extraction, render_items
from pilepick.core.errors import AssetFileError, InvalidArgumentError

# A small, quick network: enough to show it learns the foreground, not the default's quality.
QUICK = CNNConfig(crop_size=48, channels=8, iterations=120, batch_size=8, seed=0, threads=1)


def disc_image(rng: np.random.Generator, size: int = 64, level: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """A bright disc on a dim, noisy backdrop, and its exact mask."""
    rr, cc = np.mgrid[0:size, 0:size]
    mask = (rr - size / 2) ** 2 + (cc - size / 2 - 3) ** 2 < (size / 4) ** 2
    image = rng.normal(level, 3, (size, size, 3))
    image[mask] = rng.normal(150, 20, (int(mask.sum()), 3))
    return np.clip(image, 0, 255).astype(np.uint8), mask


@pytest.fixture(scope="module")
def items(catalog: Catalog):
    names = ["avery_binder", "black_fashion_gloves", "duct_tape", "expo_eraser", "hand_weight", "windex"]
    return render_items(catalog.subset(names), ItemsConfig(views=2, size=96, seed=1))


def test_thresholding_finds_a_disc_on_a_noisy_backdrop():
    rng = np.random.default_rng(0)
    image, mask = disc_image(rng)
    for threshold in ("auto", "otsu", 40):
        assert mask_iou(threshold_mask(image, ThresholdConfig(threshold=threshold)), mask) > 0.95, threshold
    # a threshold below the backdrop's level takes the backdrop for foreground
    assert mask_iou(threshold_mask(image, ThresholdConfig(threshold=5, open_radius=0)), mask) < 0.5


def test_clean_up_drops_specks_and_fills_holes_only_when_asked():
    mask = np.zeros((40, 40), bool)
    mask[5:30, 5:30] = True
    mask[12:20, 12:20] = False  # a hole
    mask[35, 35] = True  # a speck
    mask[2:4, 36:39] = True  # a tiny blob, far smaller than the main one
    cleaned = clean_mask(mask)
    assert not cleaned[35, 35] and not cleaned[2:4, 36:39].any()
    assert not cleaned[15, 15]
    assert clean_mask(mask, ThresholdConfig(fill_holes=True))[15, 15]


def test_mask_iou():
    a = np.zeros((4, 4), bool)
    b = a.copy()
    assert mask_iou(a, b) == 1.0
    a[0, :2] = True
    b[0, 1:3] = True
    assert mask_iou(a, b) == pytest.approx(1 / 3)
    with pytest.raises(InvalidArgumentError, match="shapes"):
        mask_iou(a, np.zeros((3, 3), bool))


def test_both_methods_match_the_exact_masks_of_rendered_items(items):
    report = evaluate_extraction(items, cnn=QUICK)
    assert len(report.threshold_iou) == len(report.cnn_iou) == 12
    assert report.mean_threshold > 0.85
    assert report.mean_cnn > 0.8  # 0.87 with this quick config (seeds 0-2); ~0.98 with the default
    assert set(report.per_object()) == {o.name for o in items.objects}


def test_cnn_learns_from_noisy_labels_and_is_deterministic():
    rng = np.random.default_rng(3)
    pairs = [disc_image(rng) for _ in range(6)]
    images = [p[0] for p in pairs]
    labels = [p[1] for p in pairs]
    a = train_foreground_cnn(images, labels, CNNConfig(crop_size=48, channels=8, iterations=60, threads=1))
    assert np.mean(a.losses[-10:]) < 0.5 * np.mean(a.losses[:5])
    few = CNNConfig(crop_size=48, channels=8, iterations=5, seed=7, threads=1)
    assert train_foreground_cnn(images, labels, few).losses == train_foreground_cnn(images, labels, few).losses
    image, mask = disc_image(rng)
    assert mask_iou(a.predict(image), mask) > 0.9
    # any size goes through the fully convolutional network, shrunk above max_size
    big = np.kron(image, np.ones((5, 5, 1), np.uint8))
    assert a.predict(big).shape == big.shape[:2]


def test_extract_folder_masks(tmp_path):
    rng = np.random.default_rng(0)
    for rel in ("a.png", "sub/b.png"):
        write_rgb(tmp_path / "in" / rel, disc_image(rng)[0])
    paths = extract_folder_masks(tmp_path / "in", tmp_path / "out", "threshold")
    assert sorted(p.relative_to(tmp_path / "out").as_posix() for p in paths) == ["a.png", "sub/b.png"]
    assert read_mask(paths[0]).shape == (64, 64)
    with pytest.raises(AssetFileError, match="missing"):
        extract_folder_masks(tmp_path / "missing", tmp_path / "out")
    with pytest.raises(InvalidArgumentError, match="method"):
        extract_masks([disc_image(rng)[0]], method="magic")


def test_bad_configs_are_rejected():
    with pytest.raises(InvalidArgumentError, match="threshold"):
        ThresholdConfig(threshold="median")
    with pytest.raises(InvalidArgumentError, match="crop_size"):
        CNNConfig(crop_size=30)
    with pytest.raises(InvalidArgumentError, match="image"):
        threshold_mask(np.zeros((4, 4), np.uint8))
