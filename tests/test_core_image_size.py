"""Tests for pilepick.core.image_size: sizes in pixels chosen at the default image width."""

from __future__ import annotations

from pilepick.core.image_size import DEFAULT_SIZE, at_width
from pilepick.sim import render


def test_at_width_scales_lengths_with_the_width_and_areas_with_its_square():
    assert render.DEFAULT_SIZE is DEFAULT_SIZE and DEFAULT_SIZE == (320, 240)  # the renderer uses this one
    assert at_width(6, 320) == 6 and at_width(6, 640) == 12 and at_width(6, 160) == 3
    assert at_width(80, 640, power=2) == 320 and at_width(80, 160, power=2) == 20
    assert at_width(3, 10) == 1  # never below one pixel
