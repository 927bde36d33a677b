from __future__ import annotations

import numpy as np
import pytest

from pilepick.errors import InvalidArgumentError
from pilepick.policies.pixels import pick_pixel, top_depth


def test_pick_pixel_is_the_centre_of_a_flat_top():
    depth = np.full((40, 60), 1.0, np.float32)
    visible = np.zeros((40, 60), bool)
    visible[5:35, 10:50] = True
    depth[5:35, 10:30] = 0.80  # a higher, flat step on the left half
    depth[5:35, 30:50] = 0.95
    row, col = pick_pixel(visible, depth)
    assert 5 <= row < 35 and 10 <= col < 30  # on the higher part
    assert abs(row - 19.5) <= 3 and abs(col - 19.5) <= 4


def test_pick_pixel_avoids_slopes():
    depth = np.full((30, 30), 0.8, np.float32)
    depth[:, 15:] = 0.8 + 0.01 * np.arange(15)  # a ramp on the right: not flat
    visible = np.ones((30, 30), bool)
    _, col = pick_pixel(visible, depth, top_band=0.2)
    assert col < 15


def test_pick_pixel_bad_input():
    with pytest.raises(InvalidArgumentError, match="empty"):
        pick_pixel(np.zeros((4, 4), bool), np.ones((4, 4)))
    with pytest.raises(InvalidArgumentError, match="shape"):
        pick_pixel(np.ones((4, 4), bool), np.ones((4, 5)))


def test_top_depth():
    depth = np.linspace(0.5, 1.0, 100).reshape(10, 10)
    assert top_depth(np.ones((10, 10), bool), depth, quantile=0.0) == pytest.approx(0.5)
    assert top_depth(np.zeros((10, 10), bool), depth) == float("inf")


def test_highest_mask_ignores_small_masks():
    depth = np.full((10, 10), 1.0)
    depth[0, 0] = 0.2  # one stray high pixel
    depth[5:, 5:] = 0.6
    masks = np.zeros((3, 10, 10), bool)
    masks[0, 0, 0] = True
    masks[1, 5:, 5:] = True
    masks[2, :3, 5:] = True
    from pilepick.policies.pixels import highest_mask

    assert highest_mask(masks, depth) == 0
    assert highest_mask(masks, depth, min_pixels=5) == 1
    assert highest_mask(np.zeros((2, 10, 10), bool), depth) is None
