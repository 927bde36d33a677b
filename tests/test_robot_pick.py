from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pilepick.assets.robot import ArmConfig, FloatingCupConfig, SuctionConfig
from pilepick.core.errors import InvalidArgumentError
from pilepick.policies.pixels import highest_mask, pick_pixel
from pilepick.robot.pick import Failure, PickConfig, PickResult, pick
from pilepick.robot.robots import ArmRobot, make_robot
from pilepick.sim.ground_truth import render_ground_truth
from pilepick.sim.pile import make_pile
from pilepick.sim.render import SceneRenderer

ROBOTS = {"arm": ArmConfig(), "floating": FloatingCupConfig()}


def _pick_top(seed: int, robot_config, num_objects: int = 10) -> tuple[PickResult, int]:
    pile = make_pile(seed, num_objects, robot=robot_config)
    robot = make_robot(pile.scene)
    with SceneRenderer(pile.scene) as renderer:
        gt = render_ground_truth(renderer)
    top = highest_mask(gt.visible_masks, gt.depth, min_pixels=50)
    pixel = pick_pixel(gt.instances[top].visible, gt.depth)
    return pick(robot, pixel, gt.depth, gt.camera, "obstacle_bin"), gt.instances[top].index


@pytest.mark.parametrize("kind", ["arm", "floating"])
def test_the_top_object_goes_to_the_obstacle_bin_in_9_of_10_piles(kind):
    outcomes = [_pick_top(seed, ROBOTS[kind]) for seed in range(10)]
    successes = sum(r.success and r.picked == top and r.placed_in == "obstacle_bin" for r, top in outcomes)
    assert successes >= 9, [(r.picked_name, r.failure) for r, _ in outcomes]
    for result, _ in outcomes:
        assert result.sim_time > 0 and result.physics_steps > 0
        assert (result.ik_iterations > 0) == (kind == "arm")


def test_arm_and_floating_cup_report_the_same_fields():
    a, _ = _pick_top(0, ROBOTS["arm"], 4)
    b, _ = _pick_top(0, ROBOTS["floating"], 4)
    assert a.to_dict().keys() == b.to_dict().keys()


def test_joint_limits_are_never_exceeded_during_a_pick():
    pile = make_pile(1, 8, robot=ArmConfig())
    robot = make_robot(pile.scene)
    assert isinstance(robot, ArmRobot)
    seen = []
    robot.tick_callbacks.append(lambda r: seen.append(r.q))
    with SceneRenderer(pile.scene) as renderer:
        gt = render_ground_truth(renderer)
    pos = max(range(len(gt.instances)), key=lambda p: gt.instances[p].visible.sum())
    pick(robot, pick_pixel(gt.instances[pos].visible, gt.depth), gt.depth, gt.camera, "target_box")
    q = np.array(seen)
    assert len(q) > 100
    assert np.all(q >= robot.limits[:, 0] - 1e-3) and np.all(q <= robot.limits[:, 1] + 1e-3)
    # Smooth: no jumps between control ticks beyond the velocity limits (2.61 rad/s x 20 ms).
    assert np.abs(np.diff(q, axis=0)).max() < 2.61 * robot.control_dt * 1.5


@pytest.fixture(scope="module")
def sparse_arm_scene():
    pile = make_pile(2, 2, robot=ArmConfig())
    robot = make_robot(pile.scene)
    with SceneRenderer(pile.scene) as renderer:
        gt = render_ground_truth(renderer)
    return pile, robot, gt


def test_empty_space_gives_no_contact(sparse_arm_scene):
    pile, robot, gt = sparse_arm_scene
    points = gt.camera.depth_to_points(gt.depth)
    box = pile.scene.layout.source_bin
    floor = (gt.instance_map < 0) & (np.abs(points[..., 2] - box.floor_z) < 0.003)
    # A floor pixel far from every object and from the walls.
    import cv2

    free = cv2.distanceTransform(floor.astype(np.uint8), cv2.DIST_L2, 5)
    row, col = np.unravel_index(int(np.argmax(free)), free.shape)
    result = pick(robot, (row, col), gt.depth, gt.camera)
    assert not result.success and result.failure == Failure.NO_CONTACT.value and result.picked is None


def test_an_unreachable_point_is_reported(sparse_arm_scene):
    _, robot, gt = sparse_arm_scene
    depth = gt.depth.copy()
    depth[0, 0] = 3.0  # the pixel's point lies 2 m below the floor, far out of reach
    result = pick(robot, (0, 0), depth, gt.camera)
    assert result.failure == Failure.UNREACHABLE.value and not result.success


@pytest.mark.parametrize("pixel", [(-1, 5), (5, 10_000), (2.5, 3), (float("nan"), 3)])
def test_invalid_pixels_raise(sparse_arm_scene, pixel):
    _, robot, gt = sparse_arm_scene
    with pytest.raises(InvalidArgumentError):
        pick(robot, pixel, gt.depth, gt.camera)


def test_unknown_destination_raises(sparse_arm_scene):
    _, robot, gt = sparse_arm_scene
    with pytest.raises(InvalidArgumentError, match="kitchen"):
        pick(robot, (100, 100), gt.depth, gt.camera, destination="kitchen")


def test_weak_suction_cannot_lift_a_heavy_object():
    weak = dataclasses.replace(FloatingCupConfig(), suction=SuctionConfig(gain=2.0))
    pile = make_pile(0, classes=["hand_weight"], robot=weak)
    robot = make_robot(pile.scene)
    with SceneRenderer(pile.scene) as renderer:
        gt = render_ground_truth(renderer)
    result = pick(robot, pick_pixel(gt.instances[0].visible, gt.depth), gt.depth, gt.camera)
    assert result.failure in (Failure.NOT_LIFTED.value, Failure.DROPPED.value)
    assert not result.success



def _trace_pick(classes: list[str], destination: str):
    """Pick the one object of a pile with the arm into ``destination``, recording each tick
    whether suction is on and the tool position (m)."""
    pile = make_pile(0, classes=classes, robot=ArmConfig())
    robot = make_robot(pile.scene)
    with SceneRenderer(pile.scene) as renderer:
        gt = render_ground_truth(renderer)
    trace = []
    robot.tick_callbacks.append(lambda r: trace.append((r.suction_on, r.tool_pose()[0])))
    result = pick(robot, pick_pixel(gt.instances[0].visible, gt.depth), gt.depth, gt.camera, destination)
    return result, trace, robot.control_dt


def test_a_held_object_is_carried_at_the_carry_speed():
    result, trace, dt = _trace_pick(["windex"], "target_box")
    assert result.success
    held = [tool[:2] for on, tool in trace if on]  # the carry is the horizontal part (lift and lowering are vertical)
    speeds = np.linalg.norm(np.diff(np.array(held), axis=0), axis=1) / dt
    carry = PickConfig().carry_speed
    # A min-jerk line peaks at 1.875x its mean speed; the transit speed (0.8 m/s) would peak at 1.5 m/s.
    assert speeds.max() <= 1.875 * carry * 1.1, speeds.max()
    assert speeds.max() >= 1.875 * carry * 0.7  # it did carry, at about that speed


def test_the_cup_rises_straight_up_after_letting_go():
    _, trace, _ = _trace_pick(["avery_binder"], "obstacle_bin")
    released = max(k for k, (on, _) in enumerate(trace) if on) + 1
    start = trace[released][1]
    for _, tool in trace[released:]:
        if tool[2] >= start[2] + PickConfig().retreat_distance - 0.005:
            break
        assert np.linalg.norm(tool[:2] - start[:2]) < 0.01, "the cup swung sideways before it rose"
    else:
        pytest.fail("the cup never rose after letting go")


@pytest.mark.parametrize("change", [dict(carry_speed=0.0), dict(transit_speed=-1.0), dict(release_wait=-0.1),
                                    dict(carry_speed=float("nan")), dict(retreat_distance="up"),
                                    dict(max_tilt_deg=90.0), dict(normal_window=0), dict(carry_speed=True)])
def test_a_bad_pick_config_is_refused_by_name(change):
    name, value = next(iter(change.items()))
    with pytest.raises(InvalidArgumentError, match=f"PickConfig.{name}"):
        PickConfig(**change)
    assert PickConfig(retreat_distance=None).retreat_distance is None  # the old pick: straight home


def test_the_normal_patch_keeps_its_size_on_the_object_at_any_camera_width():
    from types import SimpleNamespace

    from pilepick.robot.pick import normal_window_for

    config = PickConfig()
    assert [normal_window_for(config, SimpleNamespace(width=w)) for w in (320, 640, 960, 160, 32)] == [5, 10, 15, 2, 1]
    assert normal_window_for(dataclasses.replace(config, normal_window=3), SimpleNamespace(width=640)) == 6
