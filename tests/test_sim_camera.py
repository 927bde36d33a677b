from __future__ import annotations

import numpy as np
import pytest

from pilepick.core.errors import InvalidArgumentError, UnknownNameError
from pilepick.sim.ground_truth import render_ground_truth
from pilepick.sim.render import SceneRenderer


@pytest.fixture(scope="module")
def truth(pile12):
    with SceneRenderer(pile12.scene) as renderer:
        return render_ground_truth(renderer)


def test_pixel_world_round_trip(truth):
    cam = truth.camera
    for row, col, depth in [(0, 0, 0.5), (120, 160, 0.8), (239, 319, 1.0), (17, 250, 0.66)]:
        point = cam.pixel_to_world(row, col, depth)
        np.testing.assert_allclose(cam.world_to_pixel(point)[0], [row, col], atol=1e-9)


def test_depth_back_projects_onto_the_bin_floor(truth, pile12):
    """Floor pixels of the source bin (no object seen) back-project to the floor's height."""
    points = truth.camera.depth_to_points(truth.depth)
    box = pile12.scene.layout.source_bin
    floor = (truth.instance_map < 0) & (np.abs(points[..., 2] - box.floor_z) < 0.003)
    assert floor.sum() > 50
    xy = points[floor][:, :2]
    assert (np.abs(xy - box.center) <= np.array(box.inner_size) / 2 + 0.01).all()


def test_polygon_mask_of_the_bin_floor_is_where_depth_sees_inside_the_bin(truth, pile12):
    """The bin floor's image: pixels that back-project into the bin's interior (floor or objects)."""
    box = pile12.scene.layout.source_bin
    mask = truth.camera.polygon_mask(box.floor_corners())
    points = truth.camera.depth_to_points(truth.depth)
    inside = (np.abs(points[..., :2] - box.center) < np.array(box.inner_size) / 2).all(axis=-1)
    floor = np.abs(points[..., 2] - box.floor_z) < 0.003
    assert mask[floor & inside].all()  # every floor pixel is in the mask
    assert not mask[np.abs(points[..., 2]) < 0.003].any()  # the ground outside the bin is not
    assert 0.3 < mask.mean() < 0.5
    with pytest.raises(InvalidArgumentError, match="shape"):
        truth.camera.polygon_mask(box.floor_corners()[:2])
    with pytest.raises(InvalidArgumentError, match="in front"):
        truth.camera.polygon_mask(box.floor_corners() + [0.0, 0.0, 5.0])


def test_object_centre_projects_into_its_silhouette_box(truth):
    """(The box, not the mask: a roll of tape has its centre in its hole.)"""
    cam = truth.camera
    for inst in truth.instances:
        if inst.amodal.sum() < 200:
            continue
        row, col = cam.world_to_pixel(inst.pose[:3])[0]
        x, y, w, h = inst.bbox
        assert x - 1 <= col <= x + w and y - 1 <= row <= y + h, inst.name


@pytest.mark.parametrize("pixel", [(-1, 0), (0, 320), (240, 0), (1.5, 2), (np.nan, 3)])
def test_invalid_pixels(truth, pixel):
    with pytest.raises(InvalidArgumentError):
        truth.camera.check_pixel(*pixel)


def test_unknown_camera(pile12):
    with SceneRenderer(pile12.scene) as r, pytest.raises(UnknownNameError, match="nope"):
        r.camera("nope")


def test_render_size_limit(pile12):
    with pytest.raises(InvalidArgumentError, match="offscreen"):
        SceneRenderer(pile12.scene, 4000, 3000)
