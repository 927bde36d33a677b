"""The per-object augmentation's ranges (pilepick.data.synthesis), measured on the images it makes:
one mid-grey-red bar per image, affine and colour steps always on, no blur; over 40 seeded images
the bar's area, orientation, saturation and value spread over the paper's ranges (scale 0.5-1,
rotation +-180 deg, S and V x0.5-2) and stay inside them."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pilepick.data.items import ItemObject, ItemSet, ItemView
from pilepick.data.synthesis import AugmentConfig, BinView, SynthConfig, Synthesizer

pytestmark = pytest.mark.filterwarnings("ignore:__array__ implementation:DeprecationWarning")

H, W = 160, 200
COLOUR = (128, 64, 64)  # HSV: S = 127.5, V = 128: room to halve and to double
AREA = 800.0  # pixels of the bar before the affine's scale


def _images(**augment: float) -> list:
    mask = np.zeros((20, 80), bool)
    mask[5:15, 5:75] = True  # a 10 x 70 bar
    rgb = np.where(mask[..., None], np.array(COLOUR, np.uint8), 0).astype(np.uint8)
    items = ItemSet(objects=[ItemObject(name="bar", class_id=1, views=[ItemView(rgb=rgb, mask=mask, px_per_m=None)])],
                    info={"source": "test"})
    region = np.zeros((H, W), bool)
    region[10:150, 10:190] = True
    background = BinView(rgb=np.zeros((H, W, 3), np.uint8), region=region, px_per_m=400.0)
    aug = AugmentConfig(**{"hsv_prob": 1.0, "affine_prob": 1.0, "blur_prob": 0.0, **augment})
    config = SynthConfig(width=W, height=H, max_objects=1, min_objects=1, object_area=AREA, augment=aug)
    synth = Synthesizer(items, config, background=background)
    return [synth.image(seed=3, index=k) for k in range(40)]


def _measure(image) -> tuple[float, float, float, float]:
    """(area / AREA, orientation in degrees (-90, 90], S ratio, V ratio) of the image's bar."""
    inst = image.instances[0]
    mask = inst.amodal.astype(np.uint8)
    m = cv2.moments(mask, binaryImage=True)
    angle = 0.5 * np.degrees(np.arctan2(2 * m["mu11"], m["mu20"] - m["mu02"]))
    inner = cv2.erode(inst.visible.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    hsv = cv2.cvtColor(image.rgb, cv2.COLOR_RGB2HSV).astype(np.float64)
    s, v = np.median(hsv[inner, 1]), np.median(hsv[inner, 2])
    return float(mask.sum()) / AREA, float(angle), s / 127.5, v / 128.0


def test_scale_rotation_and_colour_cover_their_ranges():
    area, angle, s, v = np.array([_measure(im) for im in _images()]).T
    assert area.min() < 0.4 and area.max() > 0.8  # scale 0.5-1: area x0.25-1
    assert area.min() > 0.2 and area.max() < 1.15
    assert np.abs(angle).max() > 60 and np.abs(angle).min() < 20  # every orientation
    assert s.min() < 0.7 and s.max() > 1.4 and s.min() > 0.45 and s.max() < 2.1
    assert v.min() < 0.7 and v.max() > 1.4 and v.min() > 0.45 and v.max() < 2.1
    assert np.corrcoef(s, v)[0, 1] < 0.8  # S and V are drawn independently


def test_without_the_steps_the_bar_keeps_its_size_orientation_and_colour():
    area, angle, s, v = np.array([_measure(im) for im in _images(hsv_prob=0.0, affine_prob=0.0)]).T
    # (a bar pasted at the bin's edge is cut by it: the median bar is whole)
    assert abs(np.median(area) - 1) < 0.05 and area.max() < 1.1
    assert np.all(np.abs(angle) < 3)
    assert np.all(np.abs(s - 1) < 0.05) and np.all(np.abs(v - 1) < 0.05)
