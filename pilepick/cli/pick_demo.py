"""``pilepick pick-demo``: pick the top-most object of a pile several times; write picks.json and pick.gif."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pilepick.cli.objects import add_objects_option, check_pile_fits, load_objects_arg


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("pick-demo", help="pick the top-most object of a pile N times; write picks.json and pick.gif")
    p.add_argument("--seed", type=int, default=0, help="pile seed (default 0)")
    p.add_argument("--num-objects", type=int, default=12, help="objects in the pile (default 12)")
    p.add_argument("--picks", type=int, default=3, help="how many picks (default 3)")
    p.add_argument("--robot", choices=("arm", "floating"), default="arm", help="the arm or the floating cup")
    p.add_argument("--gif-every", type=int, default=5, help="control ticks (20 ms) between GIF frames")
    add_objects_option(p)
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pilepick.assets.robot import ArmConfig, FloatingCupConfig
    from pilepick.core.io import atomic_write_bytes
    from pilepick.core.errors import InvalidArgumentError
    from pilepick.policies.pixels import highest_mask, pick_pixel
    from pilepick.robot.pick import pick
    from pilepick.robot.recording import FrameRecorder, write_gif
    from pilepick.robot.robots import make_robot
    from pilepick.sim.ground_truth import render_ground_truth
    from pilepick.sim.pile import make_pile
    from pilepick.sim.render import SceneRenderer

    if args.picks < 1:
        raise InvalidArgumentError(f"--picks {args.picks} must be >= 1")
    catalog = load_objects_arg(args)
    check_pile_fits(catalog, args.num_objects, args.allow_duplicates)  # before the robot and the pile are built
    pile = make_pile(args.seed, args.num_objects, robot=ArmConfig() if args.robot == "arm" else FloatingCupConfig(),
                     catalog=catalog, allow_duplicates=args.allow_duplicates)
    robot = make_robot(pile.scene)
    results = []
    with SceneRenderer(pile.scene) as renderer:
        recorder = FrameRecorder(renderer, "oblique", every=args.gif_every)
        recorder.attach(robot)
        recorder.capture()
        for _ in range(args.picks):
            remaining = [i.index for i in pile.scene.instances
                         if pile.scene.layout.source_bin.contains(pile.scene.data.xipos[i.body_id])]
            gt = render_ground_truth(renderer, indices=remaining)
            top = highest_mask(gt.visible_masks, gt.depth)
            if top is None:
                break
            pixel = pick_pixel(gt.instances[top].visible, gt.depth)
            result = pick(robot, pixel, gt.depth, gt.camera, "obstacle_bin")
            results.append(result.to_dict())
            print(f"pick {len(results)}: {gt.instances[top].name} at pixel {pixel} -> "
                  f"{'ok' if result.success else result.failure} ({result.placed_in}); "
                  f"{result.sim_time:.2f} s sim, {result.wall_time:.3f} s wall, {result.ik_iterations} IK solves")
        recorder.detach(robot)
    atomic_write_bytes(args.out / "picks.json",
                       json.dumps({"seed": args.seed, "robot": args.robot, "picks": results}, indent=2).encode())
    write_gif(args.out / "pick.gif", recorder.frames)
    print(f"wrote {args.out}/picks.json and {args.out}/pick.gif ({len(recorder.frames)} frames)")
    return 0
