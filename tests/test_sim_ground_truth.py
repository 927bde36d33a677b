from __future__ import annotations

import warnings

import numpy as np
import pytest

from pilepick.sim.ground_truth import mask_bbox, render_ground_truth
from pilepick.sim.pile import make_pile
from pilepick.sim.render import SceneRenderer


@pytest.fixture(scope="module")
def truth(pile12):
    with SceneRenderer(pile12.scene) as renderer:
        return render_ground_truth(renderer)


def test_one_entry_per_object_with_catalog_labels(truth, pile12):
    assert [i.name for i in truth.instances] == list(pile12.class_names)
    assert [i.class_id for i in truth.instances] == [o.class_id for o in pile12.objects]


def test_visible_inside_amodal_and_visible_masks_disjoint(truth):
    visible = truth.visible_masks
    for inst in truth.instances:
        assert not (inst.visible & ~inst.amodal).any()
        assert not (inst.visible & inst.occluded).any()
    assert visible.sum(axis=0).max() <= 1


def test_visible_masks_are_the_instance_map(truth):
    for pos, inst in enumerate(truth.instances):
        np.testing.assert_array_equal(inst.visible, truth.instance_map == inst.index)


def test_ratios_in_unit_interval(truth):
    ratios = np.array([i.occlusion_ratio for i in truth.instances])
    assert ((ratios >= 0) & (ratios <= 1)).all()
    np.testing.assert_allclose(truth.occlusion.occlusion_ratio[truth.occlusion.amodal_area > 0],
                               ratios[truth.occlusion.amodal_area > 0])
    assert ((truth.occlusion.inter_ratio >= 0) & (truth.occlusion.inter_ratio <= 1)).all()


def test_graph_edges_match_a_hand_count_on_the_masks(truth):
    status = truth.occlusion
    n = len(truth.instances)
    for j in range(n):
        for i in range(n):
            if i == j:
                assert not status.occludes[j, i]
                continue
            amodal = truth.instances[i].amodal.sum()
            hidden = (truth.instances[j].visible & truth.instances[i].occluded).sum()
            r = hidden / amodal if amodal else 0.0
            assert status.occludes[j, i] == (r >= 0.1 and hidden > 0), (j, i, r)


def test_a_pile_is_a_pile(truth):
    """Objects hide each other: some are occluded, some occlude others."""
    assert truth.occlusion.occludes.any()
    assert any(i.occlusion_ratio >= 0.3 for i in truth.instances)


def test_hidden_pixels_are_mostly_behind_other_objects(truth):
    """Occluded pixels are where another object is seen (a few are hidden by the bin's walls)."""
    status = truth.occlusion
    explained = status.overlap.sum(axis=0).sum()
    assert explained >= 0.9 * status.occluded_area.sum()


def test_a_lone_object_is_fully_visible(catalog):
    pile = make_pile(0, classes=["tissue_box"], catalog=catalog)
    with SceneRenderer(pile.scene) as r:
        (inst,) = render_ground_truth(r).instances
    assert inst.visible.sum() > 500
    assert inst.occlusion_ratio < 0.01


def test_boxes_enclose_masks(truth):
    for inst in truth.instances:
        x, y, w, h = inst.bbox
        if not inst.visible.any():
            continue
        assert inst.amodal[y:y + h, x:x + w].sum() == inst.amodal.sum()
        vx, vy, vw, vh = inst.visible_bbox
        assert x <= vx and y <= vy and vx + vw <= x + w and vy + vh <= y + h


def test_mask_bbox_by_hand():
    mask = np.zeros((5, 6), bool)
    mask[1:3, 2:5] = True
    assert mask_bbox(mask) == (2, 1, 3, 2)
    assert mask_bbox(np.zeros((4, 4), bool)) == (0, 0, 0, 0)


def test_support_graph_is_physical(truth):
    """Every object rests on the bin or on another object; nobody rests on itself."""
    support = truth.support
    n = len(truth.instances)
    assert not np.diag(support.rests_on).any()
    for i in range(n):
        assert support.on_container[i] or support.rests_on[i].any(), truth.instances[i].name


def test_upper_objects_are_higher(truth):
    for i, j in zip(*np.nonzero(truth.support.rests_on)):
        assert truth.instances[i].pose[2] > truth.instances[j].pose[2] - 0.05


def test_depth_is_metric_and_rgb_is_uint8(truth, pile12):
    h, w = truth.depth.shape
    assert truth.rgb.shape == (h, w, 3) and truth.rgb.dtype == np.uint8
    assert truth.depth.dtype == np.float32
    cam_z = truth.camera.position[2]
    floor = pile12.scene.layout.source_bin.floor_z
    # Inside the bin, depth lies between the camera and the bin floor.
    inside = truth.depth[h // 2 - 5:h // 2 + 5, w // 2 - 5:w // 2 + 5]
    assert (inside <= cam_z - floor + 1e-3).all() and (inside > 0.3).all()


def test_ground_truth_is_deterministic(catalog):
    def render(seed: int) -> tuple[bytes, bytes]:
        pile = make_pile(seed, 6, catalog=catalog)
        with SceneRenderer(pile.scene) as r:
            gt = render_ground_truth(r)
        return gt.rgb.tobytes(), np.stack([i.amodal for i in gt.instances]).tobytes()

    assert render(11) == render(11)


def _wedge_scene(tmp_path):
    """A thin plate wedged between the bin's -x wall and a can lying along the wall, off the floor."""
    import trimesh

    from pilepick.assets import load_external
    from pilepick.sim.scene import build_scene

    r, t = 0.04, 0.004  # can radius, plate thickness (m)
    can = trimesh.creation.cylinder(radius=r, height=0.10, sections=64)
    can.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1.0, 0.0, 0.0)))  # axis along y
    plate = trimesh.creation.box((t, 0.05, 0.03))
    for name, mesh, mass in (("can", can, 0.4), ("plate", plate, 0.05)):
        (tmp_path / name).mkdir(parents=True)
        mesh.export(str(tmp_path / name / f"{name}.obj"))
        (tmp_path / name / "metadata.json").write_text(f'{{"mass": {mass}}}')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        objects = load_external(tmp_path)
    scene = build_scene([objects.get("can"), objects.get("plate")])
    box = scene.layout.source_bin
    wall_x = box.center[0] - box.inner_size[0] / 2
    can_z = box.floor_z + r
    scene.set_object_pose(0, np.array([wall_x + r + 1e-4, box.center[1], can_z - 2e-4, 1, 0, 0, 0]))
    # The plate's lower edge meets the can where the can's surface faces mostly sideways.
    z = can_z + np.sqrt(r**2 - (r - t) ** 2) + 0.015 + 2e-3
    while True:  # lower the plate until it presses 0.2 mm into the can
        scene.set_object_pose(1, np.array([wall_x + t / 2 - 2e-4, box.center[1], z, 1, 0, 0, 0]))
        scene.wake()
        geom_inst = scene.geom_to_instance()
        if any(c.dist < -2e-4 for c in scene.data.contact[:scene.data.ncon]
               if {int(geom_inst[c.geom1]), int(geom_inst[c.geom2])} == {0, 1}):
            return scene
        z -= 1e-4


def test_a_plate_wedged_between_a_wall_and_a_round_can_rests_on_the_can(tmp_path):
    import mujoco

    from pilepick.sim.ground_truth import support_graph

    scene = _wedge_scene(tmp_path)
    geom_inst = scene.geom_to_instance()
    normals = [abs(c.frame[2]) for c in scene.data.contact[:scene.data.ncon]
               if {int(geom_inst[c.geom1]), int(geom_inst[c.geom2])} == {0, 1}]
    assert normals and max(normals) < 0.5  # a normal-based rule sees no support here
    plate_bottom = scene.object_pose(1)[2] - 0.015
    assert plate_bottom > scene.layout.source_bin.floor_z + 0.03  # far above the floor
    support = support_graph(scene)
    assert support.supporters(1) == [0]
    assert support.on_container[0] and not support.rests_on[0].any()
    mujoco.mj_forward(scene.model, scene.data)  # the graph left the scene's data alone


def _stack_scene(tmp_path):
    """Three boxes stacked top (A) on middle (B) on bottom (C) on the bin floor, and a box D on the
    floor beside them; settled for 1 s of simulated time. Instances in the order A, B, C, D."""
    import mujoco
    import trimesh

    from pilepick.assets import load_external
    from pilepick.sim.scene import build_scene

    h = 0.04  # every box is 4 cm tall
    boxes = (("a_top", 0.06, 0.1), ("b_middle", 0.08, 0.2), ("c_bottom", 0.10, 0.3), ("d_aside", 0.06, 0.1))
    for name, side, mass in boxes:  # side (m), mass (kg)
        (tmp_path / name).mkdir(parents=True)
        trimesh.creation.box((side, side, h)).export(str(tmp_path / name / f"{name}.obj"))
        (tmp_path / name / "metadata.json").write_text(f'{{"mass": {mass}}}')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        objects = load_external(tmp_path)
    scene = build_scene([objects.get(name) for name, _, _ in boxes])
    box = scene.layout.source_bin
    x, y, floor = box.center[0], box.center[1], box.floor_z
    for index, z_level in enumerate((2, 1, 0)):  # A, B, C: centres 0.5, 1.5, 2.5 box heights up, 1 mm apart
        scene.set_object_pose(index, np.array([x - 0.04, y, floor + h * (z_level + 0.5) + 1e-3 * z_level,
                                               1, 0, 0, 0]))
    scene.set_object_pose(3, np.array([x + 0.08, y, floor + h / 2 + 1e-3, 1, 0, 0, 0]))
    scene.wake()
    for _ in range(int(round(1.0 / scene.model.opt.timestep))):
        mujoco.mj_step(scene.model, scene.data)
    return scene


def test_support_graph_of_a_known_stack(tmp_path):
    """A rests on B only, B on C only (not on the floor, not on A), C and D on the bin floor only."""
    from pilepick.sim.ground_truth import support_graph

    scene = _stack_scene(tmp_path)
    assert [i.name for i in scene.instances] == ["a_top", "b_middle", "c_bottom", "d_aside"]
    floor, h = scene.layout.source_bin.floor_z, 0.04
    heights = [scene.object_pose(i)[2] - floor for i in range(4)]
    np.testing.assert_allclose(heights, [2.5 * h, 1.5 * h, 0.5 * h, 0.5 * h], atol=3e-3)  # the stack stood
    support = support_graph(scene)
    expected = np.zeros((4, 4), bool)
    expected[0, 1] = expected[1, 2] = True  # rests_on[i, j]: i rests on j
    np.testing.assert_array_equal(support.rests_on, expected)
    np.testing.assert_array_equal(support.on_container, [False, False, True, True])
    assert [support.supporters(i) for i in range(4)] == [[1], [2], [], []]
    assert support.to_dict() == {"rests_on": [[0, 1], [1, 2]], "on_container": [2, 3]}
