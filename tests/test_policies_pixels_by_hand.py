"""pilepick.policies.pixels on hand-made masks and depths, with answers found by geometry: the
centre of a square or of a ridge, the depth band and flatness thresholds on both sides, the
median surface, missing depth, the fallbacks, and the unexplained regions' thresholds."""

from __future__ import annotations

import numpy as np
import pytest

from pilepick.core.errors import InvalidArgumentError
from pilepick.policies.pixels import (depth_image, highest_mask, pick_pixel, top_depth, touching_higher,
                                      unexplained_regions)


def _box(shape: tuple[int, int], rows: slice, cols: slice) -> np.ndarray:
    m = np.zeros(shape, bool)
    m[rows, cols] = True
    return m


# --- pick_pixel: where the distance transform puts the pick ----------------------------------


def test_an_odd_square_is_picked_at_its_centre_pixel() -> None:
    """An 11 x 11 flat square has one pixel farthest from its border: its centre, 6 px from the
    outside; at the image corner the image border counts as the region's border."""
    depth = np.full((30, 40), 0.8, np.float32)
    assert pick_pixel(_box((30, 40), slice(5, 16), slice(20, 31)), depth) == (10, 25)
    assert pick_pixel(_box((30, 40), slice(0, 11), slice(0, 11)), depth) == (5, 5)
    assert pick_pixel(_box((30, 40), slice(19, 30), slice(29, 40)), depth) == (24, 34)
    one = _box((30, 40), slice(3, 4), slice(7, 8))  # a single pixel
    assert pick_pixel(one, depth) == (3, 7)


def test_a_ridge_of_maxima_is_picked_in_its_middle() -> None:
    """A 5 x 21 bar: row 12 (3 px from the outside) from col 7 to col 23 is a ridge of maxima;
    its middle is col 15. Standing, 21 x 5: col 12, rows 7-23: row 15."""
    depth = np.full((30, 40), 0.8, np.float32)
    assert pick_pixel(_box((30, 40), slice(10, 15), slice(5, 26)), depth) == (12, 15)
    assert pick_pixel(_box((30, 40), slice(5, 26), slice(10, 15)), depth) == (15, 12)


def test_the_visible_mask_may_be_0_1_integers() -> None:
    depth = np.full((30, 40), 0.8, np.float32)
    assert pick_pixel(_box((30, 40), slice(5, 16), slice(20, 31)).astype(np.uint8), depth) == (10, 25)


# --- pick_pixel: the surface band and flatness -----------------------------------------------


def _two_levels(step: float) -> np.ndarray:
    """(30, 60) depth: cols 0-19 at 0.80 m, cols 20-59 ``step`` metres lower (deeper)."""
    depth = np.full((30, 60), 0.80, np.float32)
    depth[:, 20:] = 0.80 + step
    return depth


def test_the_default_surface_band_is_three_centimetres() -> None:
    """A 2.5 cm lower level lies inside the default 3 cm band: the larger, lower part (cols 21-59
    once the two columns at the step are not flat) holds the pick; 3.5 cm lower: outside the band,
    only cols 0-18 of the top level."""
    visible = np.ones((30, 60), bool)
    _, col = pick_pixel(visible, _two_levels(0.025))
    assert 30 <= col <= 50
    _, col = pick_pixel(visible, _two_levels(0.035))
    assert 5 <= col <= 13
    _, col = pick_pixel(visible, _two_levels(0.025), top_band=0.02)  # a narrower band leaves it out
    assert 5 <= col <= 13


def test_the_surface_band_includes_its_edge() -> None:
    """Levels exact in binary: the top at 0.5 m and a level at 0.75 m, a band of 0.25 m: the lower
    level is in the band (<=)."""
    depth = np.full((30, 60), 0.5, np.float32)
    depth[:, 20:] = 0.75
    _, col = pick_pixel(np.ones((30, 60), bool), depth, top_band=0.25, flat_tol=1.0)
    assert 25 <= col <= 35  # the whole mask: its centre
    _, col = pick_pixel(np.ones((30, 60), bool), depth, top_band=0.24, flat_tol=1.0)
    assert 8 <= col <= 11  # cols 0-19 alone


def _ramp_then_flat(slope: float) -> np.ndarray:
    """(30, 60) depth: cols 30-59 flat at 0.8 m; cols 0-29 rising towards col 0 by ``slope``
    metres per pixel (continuous at col 30). Sobel over the ramp: 8 * slope, so its flatness
    measure is 2 * slope."""
    depth = np.full((30, 60), 0.8, np.float32)
    depth[:, :30] = 0.8 - slope * (30 - np.arange(30, dtype=np.float32))
    return depth


def test_flatness_is_a_depth_change_under_flat_tol_over_two_pixels() -> None:
    """Default flat_tol 3 mm: a ramp of 1.6 mm per pixel (3.2 mm over two) is not flat, so the
    pick is in the flat right half; 1.4 mm per pixel (2.8 mm) is flat: the whole mask's centre."""
    visible = np.ones((30, 60), bool)
    _, col = pick_pixel(visible, _ramp_then_flat(0.0016), top_band=0.2)
    assert 38 <= col <= 51
    _, col = pick_pixel(visible, _ramp_then_flat(0.0014), top_band=0.2)
    assert 27 <= col <= 32
    _, col = pick_pixel(visible, _ramp_then_flat(0.0014), top_band=0.2, flat_tol=0.0025)
    assert 38 <= col <= 51


def test_without_a_flat_pixel_the_band_then_the_mask_is_used() -> None:
    """A steep ramp everywhere (no flat pixel): the band below the top (cols 0-2 within 3 cm:
    1 cm per pixel); with the band empty of flat pixels and a zero band, the top pixels alone."""
    depth = np.tile(0.5 + 0.01 * np.arange(40, dtype=np.float32), (20, 1))
    row, col = pick_pixel(np.ones((20, 40), bool), depth)
    assert col <= 3 and 7 <= row <= 12
    # a mask on a ramp with a band that only its top column reaches: that column
    visible = _box((20, 40), slice(4, 15), slice(10, 30))
    row, col = pick_pixel(visible, depth, top_band=0.0)
    assert col == 10 and row == 9


def test_median_surface_picks_the_middle_level() -> None:
    """Three levels side by side: 9 cols at 0.80 m, 12 at 0.90 m, 9 at 1.00 m. The median depth
    is 0.90: its level (flat inside cols 10-19) holds the pick; the default, the top level."""
    depth = np.full((20, 30), 0.80, np.float32)
    depth[:, 9:21] = 0.90
    depth[:, 21:] = 1.00
    visible = np.ones((20, 30), bool)
    row, col = pick_pixel(visible, depth, surface="median")
    assert 10 <= col <= 19 and depth[row, col] == np.float32(0.90) and 8 <= row <= 11
    _, col = pick_pixel(visible, depth)
    assert col <= 7


def test_median_surface_band_reaches_a_near_level() -> None:
    """The median level at 0.90 m (most pixels) and a 2 cm higher level in the default band: both
    are the surface; 4 cm higher: only the median level. (A flat_tol of 5 cm lets the steps
    count as flat, so that the surface alone decides.)"""
    depth = np.full((20, 60), 0.90, np.float32)
    depth[:, :20] = 0.88
    visible = np.ones((20, 60), bool)
    _, col = pick_pixel(visible, depth, surface="median", flat_tol=0.05)
    assert 25 <= col <= 34  # the whole mask
    depth[:, :20] = 0.86
    _, col = pick_pixel(visible, depth, surface="median", flat_tol=0.05)
    assert 35 <= col <= 45  # cols 20-59


# --- pick_pixel: missing depth ---------------------------------------------------------------


def test_missing_depth_is_never_the_surface() -> None:
    """NaN pixels count as infinitely far: on a flat plate with a NaN patch at its left, the pick
    is on finite depth in the part away from the patch, with either surface; with most of the
    mask NaN the median is taken over the finite pixels."""
    depth = np.full((20, 30), 0.9, np.float32)
    depth[5:15, 5:10] = np.nan
    visible = _box((20, 30), slice(5, 15), slice(5, 25))
    for surface in ("top", "median"):
        row, col = pick_pixel(visible, depth, surface=surface)
        assert np.isfinite(depth[row, col]) and col >= 15 and 5 <= row < 15
    mostly_nan = depth.copy()
    mostly_nan[5:15, 5:17] = np.nan  # 120 NaN pixels, 80 at 0.9 m
    row, col = pick_pixel(visible, mostly_nan, surface="median")
    assert np.isfinite(mostly_nan[row, col]) and 19 <= col <= 23


def test_no_finite_depth_falls_back_to_the_mask_centre() -> None:
    depth = np.full((30, 40), np.nan, np.float32)
    visible = _box((30, 40), slice(5, 16), slice(20, 31))
    with np.errstate(invalid="ignore"):  # the band's |inf - inf| is NaN: no pixel is in it
        assert pick_pixel(visible, depth) == (10, 25)
        assert pick_pixel(visible, depth, surface="median") == (10, 25)
        inf = np.full((30, 40), np.inf, np.float32)
        assert pick_pixel(visible, inf, surface="median") == (10, 25)


# --- pick_pixel: errors ----------------------------------------------------------------------


def test_pick_pixel_errors_name_the_bad_value() -> None:
    with pytest.raises(InvalidArgumentError, match=r"^surface must be one of \('top', 'median', 'piece'\), got 'lowest'$"):
        pick_pixel(np.ones((4, 4), bool), np.ones((4, 4)), surface="lowest")
    with pytest.raises(InvalidArgumentError, match=r"^visible \(4, 4\) and depth \(4, 5\) must be equal \(H, W\) shapes$"):
        pick_pixel(np.ones((4, 4), bool), np.ones((4, 5)))
    with pytest.raises(InvalidArgumentError, match=r"^visible \(2, 4, 4\) and depth \(2, 4, 4\)"):
        pick_pixel(np.ones((2, 4, 4), bool), np.ones((2, 4, 4)))
    with pytest.raises(InvalidArgumentError, match=r"^the visible mask is empty: nothing to pick$"):
        pick_pixel(np.zeros((4, 4), bool), np.ones((4, 4)))


# --- depth, top depth and the highest mask ---------------------------------------------------


def test_depth_image_drops_the_channel() -> None:
    d = np.arange(20, dtype=np.float32).reshape(4, 5)
    assert np.array_equal(depth_image({"depth": d[..., None]}), d)
    assert depth_image({"depth": d[..., None]}).shape == (4, 5)
    assert depth_image({"depth": d}) is not None and np.array_equal(depth_image({"depth": d}), d)


def test_top_depth_is_the_tenth_percentile_by_default() -> None:
    """Ten pixels at 0.1 ... 1.0 m: the 0.1 quantile (linear) is 0.1 + 0.9 * 0.1 = 0.19."""
    depth = np.linspace(0.1, 1.0, 10).reshape(1, 10)
    assert top_depth(np.ones((1, 10), bool), depth) == pytest.approx(0.19)
    assert top_depth(np.ones((1, 10), bool), depth, quantile=0.5) == pytest.approx(0.55)
    assert top_depth(np.ones((1, 10), np.uint8), depth, quantile=1.0) == pytest.approx(1.0)


def test_highest_mask_counts_min_pixels_inclusively() -> None:
    depth = np.full((10, 10), 1.0)
    depth[0, :3] = 0.3  # a 3-pixel high object
    depth[5:, 5:] = 0.6
    masks = [_box((10, 10), slice(0, 1), slice(0, 3)), _box((10, 10), slice(5, 10), slice(5, 10))]
    assert highest_mask(masks, depth, min_pixels=3) == 0
    assert highest_mask(masks, depth, min_pixels=4) == 1
    assert highest_mask(masks, depth, min_pixels=26) is None
    assert highest_mask([], depth) is None


# --- unexplained regions ---------------------------------------------------------------------


def _floor(shape: tuple[int, int] = (40, 60)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A bin floor at 1.0 m filling the image, its bin mask and an empty ``explained``."""
    return np.full(shape, 1.0, np.float32), np.ones(shape, bool), np.zeros(shape, bool)


def test_unexplained_height_threshold_is_strict_and_one_centimetre_by_default() -> None:
    depth, inside, nothing = _floor()
    depth[5:15, 5:20] = 0.985  # 1.5 cm high: something
    depth[25:35, 30:45] = 0.995  # 5 mm high: floor
    regions = unexplained_regions(depth, inside, nothing)
    assert len(regions) == 1 and regions[0][10, 10]
    depth, inside, nothing = _floor()
    depth[5:15, 5:20] = 0.75  # exactly min_height (binary-exact) above the floor: not above it
    depth[25:35, 30:45] = 0.70
    regions = unexplained_regions(depth, inside, nothing, min_height=0.25)
    assert len(regions) == 1 and regions[0][30, 40] and not regions[0][10, 10]


def test_unexplained_min_area_is_inclusive_and_eighty_by_default() -> None:
    """Without the opening (a 1 px kernel) areas are exact: 8 x 10 = 80 px is kept, 79 px not."""
    depth, inside, nothing = _floor()
    depth[2:10, 2:12] = 0.9  # 80 px
    depth[20:28, 30:40] = 0.9
    depth[27, 39] = 1.0  # 79 px
    regions = unexplained_regions(depth, inside, nothing, open_px=1)
    assert len(regions) == 1 and regions[0].sum() == 80 and regions[0][5, 5]
    assert len(unexplained_regions(depth, inside, nothing, open_px=1, min_area=79)) == 2


def test_unexplained_regions_are_eight_connected() -> None:
    depth, inside, nothing = _floor()
    depth[0:10, 0:10] = 0.9
    depth[10:20, 10:20] = 0.9  # touches the first square at a corner only
    (region,) = unexplained_regions(depth, inside, nothing, open_px=1)
    assert region.sum() == 200


def test_the_default_opening_keeps_a_five_pixel_strip() -> None:
    """The 5 x 5 ellipse fits in a strip 5 px wide (kept, less its corners) but not in one 4 px wide."""
    depth, inside, nothing = _floor()
    depth[10:15, 5:45] = 0.9  # 5 x 40
    depth[25:29, 5:45] = 0.9  # 4 x 40
    (region,) = unexplained_regions(depth, inside, nothing)
    assert region[12, 25] and not region[27, 25] and 180 <= region.sum() <= 200


def test_the_floor_is_the_deepest_finite_depth_in_the_bin() -> None:
    """NaN depth in the bin is neither floor nor something; depth outside the bin (deeper here)
    does not set the floor; a bin of NaN alone has nothing."""
    depth, inside, nothing = _floor()
    depth[30:40, :] = np.nan
    depth[5:15, 5:20] = 0.9
    depth[:, 55:] = 2.0
    inside[:, 55:] = False
    (region,) = unexplained_regions(depth, inside, nothing)
    assert region[10, 10] and not region[35, 30].any() and 0.9 * 150 <= region.sum() <= 150
    nan = np.full((40, 60), np.nan, np.float32)
    assert unexplained_regions(nan, np.ones((40, 60), bool), nothing) == []


def test_unexplained_regions_shape_errors() -> None:
    depth, inside, nothing = _floor()
    with pytest.raises(InvalidArgumentError, match=r"^bin_mask \(40, 60\), explained \(4, 60\) and depth \(40, 60\)"):
        unexplained_regions(depth, inside, nothing[:4])


# --- boundaries: exact in binary -------------------------------------------------------------


def test_a_pick_in_the_last_row_or_column_of_the_image() -> None:
    depth = np.full((30, 40), 0.8, np.float32)
    assert pick_pixel(_box((30, 40), slice(29, 30), slice(39, 40)), depth) == (29, 39)
    assert pick_pixel(_box((30, 40), slice(29, 30), slice(10, 11)), depth) == (29, 10)
    assert pick_pixel(_box((30, 40), slice(12, 13), slice(39, 40)), depth) == (12, 39)


def test_an_integer_mask_selects_its_pixels_not_rows_of_the_image() -> None:
    """A 0/1 uint8 mask on two levels (0.8 m left, 0.9 m right) under image rows 0-1 at 0.5 m:
    the top is the mask's 0.8 m part, not a depth read from rows 0 and 1."""
    depth = np.full((30, 40), 0.9, np.float32)
    depth[:2] = 0.5
    depth[10:21, 5:20] = 0.8
    mask = _box((30, 40), slice(10, 21), slice(5, 36)).astype(np.uint8)
    row, col = pick_pixel(mask, depth)
    assert 10 <= row <= 20 and 9 <= col <= 14


def test_the_median_band_includes_its_edge() -> None:
    """Median level 0.5 m (cols 0-39), a level at 0.75 m (cols 40-59), band 0.25 m: both are the
    surface (<=), so the pick is the whole mask's centre; a band of 0.24 m leaves cols 40-59 out."""
    depth = np.full((20, 60), 0.5, np.float32)
    depth[:, 40:] = 0.75
    visible = np.ones((20, 60), bool)
    _, col = pick_pixel(visible, depth, top_band=0.25, flat_tol=1.0, surface="median")
    assert 25 <= col <= 34
    _, col = pick_pixel(visible, depth, top_band=0.24, flat_tol=1.0, surface="median")
    assert 15 <= col <= 24


def test_a_slope_along_the_rows_is_not_flat() -> None:
    """The ramp of the flatness test turned by 90 degrees: rows 0-29 rising by 1.6 mm per row,
    rows 30-59 flat: the pick is in the flat bottom half."""
    depth = np.full((60, 30), 0.8, np.float32)
    depth[:30, :] = (0.8 - 0.0016 * (30 - np.arange(30, dtype=np.float32)))[:, None]
    row, _ = pick_pixel(np.ones((60, 30), bool), depth, top_band=0.2)
    assert 38 <= row <= 51


def test_flatness_is_strict_at_flat_tol() -> None:
    """A ramp of 0.125 m per pixel (binary-exact) measures exactly 0.25: with flat_tol 0.25 it is
    not flat (the pick is in the flat right half); with 0.26 it is (the whole mask's centre)."""
    depth = np.full((30, 60), 5.0, np.float32)
    depth[:, :30] = 5.0 - 0.125 * (30 - np.arange(30, dtype=np.float32))
    visible = np.ones((30, 60), bool)
    _, col = pick_pixel(visible, depth, top_band=10.0, flat_tol=0.25)
    assert 38 <= col <= 51
    _, col = pick_pixel(visible, depth, top_band=10.0, flat_tol=0.26)
    assert 25 <= col <= 34


def test_the_opening_kernel_is_an_ellipse() -> None:
    """The 5 x 5 ellipse has no corner elements: opening a rectangle cuts its corner pixels but
    keeps the pixels along its edges."""
    depth, inside, nothing = _floor()
    depth[5:15, 5:20] = 0.9
    (region,) = unexplained_regions(depth, inside, nothing)
    assert not region[5, 5] and not region[14, 19] and region[5, 7] and region[7, 5] and region.sum() < 150


# --- touching_higher: neighbours standing higher along a shared border ------------------------


def test_touching_higher_finds_the_neighbours_that_stand_higher_where_they_touch() -> None:
    """A square at 0.95 m with neighbours on four sides: one 2 cm higher (found), one 1 cm lower,
    one 4 mm higher (under the 5 mm rise), one 2 cm higher beyond a 4 px gap (outside the 3 px border),
    and an empty mask."""
    shape = (40, 40)
    target = _box(shape, slice(10, 20), slice(10, 20))
    higher, lower = _box(shape, slice(10, 20), slice(0, 10)), _box(shape, slice(10, 20), slice(20, 30))
    barely, apart = _box(shape, slice(0, 10), slice(10, 20)), _box(shape, slice(24, 30), slice(10, 20))
    depth = np.full(shape, 1.0, np.float32)
    depth[target], depth[higher], depth[lower], depth[barely], depth[apart] = 0.95, 0.93, 0.96, 0.946, 0.93
    others = [higher, lower, barely, apart, np.zeros(shape, bool)]
    assert touching_higher(target, others, depth) == [0]
    assert touching_higher(target, others, depth, rise=0.003) == [0, 2]
    assert touching_higher(target, others, depth, border_px=5) == [0, 3]
    assert touching_higher(target, others, depth, rise=0.03) == []
    assert touching_higher(np.zeros(shape, bool), others, depth) == []
    holes = depth.copy()
    holes[target] = np.nan                                   # no depth on the object: nothing to compare
    assert touching_higher(target, others, holes) == []
    holes = depth.copy()
    holes[higher] = np.inf                                   # no depth on a neighbour: it is not found
    assert touching_higher(target, others, holes) == []
    with pytest.raises(InvalidArgumentError, match="shapes"):
        touching_higher(target, others, depth[:-1])
