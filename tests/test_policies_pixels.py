from __future__ import annotations

import numpy as np
import pytest

from pilepick.core.errors import InvalidArgumentError
from pilepick.policies.pixels import largest_piece, pick_pixel, top_depth, unexplained_regions


def test_pick_pixel_is_the_centre_of_a_flat_top():
    depth = np.full((40, 60), 1.0, np.float32)
    visible = np.zeros((40, 60), bool)
    visible[5:35, 10:50] = True
    depth[5:35, 10:30] = 0.80  # a higher, flat step on the left half
    depth[5:35, 30:50] = 0.95
    row, col = pick_pixel(visible, depth)
    assert 5 <= row < 35 and 10 <= col < 30  # on the higher part
    assert pick_pixel(visible, depth, surface="median")[1] < 30  # two equal levels: the higher one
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


def _bin_scene() -> tuple[np.ndarray, np.ndarray]:
    """(40, 60) depth of a bin floor at 1.0 m with two boxes (rows 5-15 at 0.9 m, 25-35 at 0.95 m)
    and a wall outside the bin mask at 0.8 m."""
    depth = np.full((40, 60), 1.0, np.float32)
    depth[5:15, 5:20] = 0.9
    depth[25:35, 30:50] = 0.95
    depth[:, 55:] = 0.8
    bin_mask = np.zeros((40, 60), np.int8)
    bin_mask[:, :55] = 1
    return depth, bin_mask


def test_unexplained_regions_are_things_in_the_bin_no_mask_covers():
    depth, bin_mask = _bin_scene()
    nothing = np.zeros(depth.shape, bool)
    regions = unexplained_regions(depth, bin_mask, nothing)
    assert len(regions) == 2 and regions[0][30, 40] and regions[1][10, 10]  # largest first; no wall
    assert 0.9 * 200 <= regions[0].sum() <= 200 and 0.9 * 150 <= regions[1].sum() <= 150  # rounded corners
    explained = np.zeros(depth.shape, bool)
    explained[4:16, 4:21] = True
    (left,) = unexplained_regions(depth, bin_mask, explained)
    assert left[30, 40] and not left[10, 10]
    # A perceived mask one pixel short of its object leaves a sliver: not a region.
    explained[:] = False
    explained[5:15, 6:20] = True
    assert len(unexplained_regions(depth, bin_mask, explained)) == 1
    assert unexplained_regions(depth, np.zeros_like(bin_mask), nothing) == []
    with pytest.raises(InvalidArgumentError, match="bin_mask"):
        unexplained_regions(depth, bin_mask[:10], nothing)


def _spilled_mask() -> tuple[np.ndarray, np.ndarray]:
    """(depth, mask): the object is 20 x 30 px flat at 0.95 m; its predicted mask spills 8 columns
    onto a neighbour standing 10 cm higher (a minority of the mask's pixels, but its highest point)."""
    depth = np.full((40, 60), 1.0, np.float32)
    depth[10:30, 10:40] = 0.95
    depth[5:35, 40:55] = 0.85
    mask = np.zeros((40, 60), bool)
    mask[10:30, 10:48] = True
    return depth, mask


def test_median_surface_ignores_a_spill_onto_a_higher_neighbour():
    depth, mask = _spilled_mask()
    row, col = pick_pixel(mask, depth, surface="median")  # the band around the median depth
    assert 10 <= row < 30 and 10 <= col < 40 and depth[row, col] == np.float32(0.95)
    _, col_top = pick_pixel(mask, depth)  # the default, below the highest pixel: on the neighbour
    assert 40 <= col_top < 48


def test_the_piece_surface_cuts_a_spill_off_at_the_neighbours_edge():
    # the step in depth at the neighbour's edge cuts the mask in two, and the object is the larger
    # piece; on a tilted object (a smooth ramp) nothing is cut
    depth, mask = _spilled_mask()
    piece = largest_piece(mask, depth)
    assert piece.any() and not piece[:, 40:].any() and piece[:, 11:39].all(axis=1)[11:29].all()
    row, col = pick_pixel(mask, depth, surface="piece")
    assert 10 <= row < 30 and 10 <= col < 40 and depth[row, col] == np.float32(0.95)
    ramp = np.tile(0.80 + 0.001 * np.arange(60, dtype=np.float32), (40, 1))  # 1 mm a pixel
    assert largest_piece(mask, ramp)[11:29, 11:47].all()
    assert pick_pixel(mask, ramp, surface="piece") == pick_pixel(mask, ramp)
    # the larger of two pieces wins even when the smaller stands higher; no piece: the whole mask
    two = np.full((40, 60), 1.0, np.float32)
    two[10:30, 10:30], two[10:30, 30:40] = 0.95, 0.90
    wide = np.zeros((40, 60), bool)
    wide[10:30, 10:40] = True
    assert largest_piece(wide, two)[:, 30:].sum() == 0
    dot = np.zeros((40, 60), bool)
    dot[3, 3] = True
    assert largest_piece(dot, two).sum() == 1 and largest_piece(dot, np.full((40, 60), np.nan)).sum() == 1


def test_surface_must_be_known():
    with pytest.raises(InvalidArgumentError, match="surface"):
        pick_pixel(np.ones((4, 4), bool), np.ones((4, 4)), surface="lowest")
