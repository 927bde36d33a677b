"""Helpers shared by the benchmark scripts (imported from the scripts' folder) and by the studies in
``experiments/`` that import this file by path (``proposals.py``, ``occluded_bias.py``: the segmenter
on a dataset split; ``unseen_occluders.py``: :func:`rollout`).

``pilepick bench`` itself judges each pick's order (:mod:`pilepick.bench.order_breaks`); :func:`rollout`
is for a study that asks something else of each state. Every script ends in :func:`run_script`.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NoReturn

# Only the standard library at import: a script imports this first, and some (data.py) set up
# threads before numpy, torch or mujoco (which reads MUJOCO_GL at import) are loaded.
if TYPE_CHECKING:
    import mujoco
    import numpy as np


def run_script(main: Callable[[], int | None]) -> NoReturn:
    """``sys.exit(main())``, ending quietly with 141 when stdout's reader has gone
    (``python benchmarks/segment_tables.py --report | head``) instead of with a traceback."""
    try:
        status = main()
        sys.stdout.flush()  # here, so that a closed stdout is caught below, not at exit
    except BrokenPipeError:
        from pilepick.core.io import SIGPIPE_STATUS, stdout_closed

        if not stdout_closed():
            raise
        status = SIGPIPE_STATUS
    sys.exit(status)


def raw_step_time(model: mujoco.MjModel, qpos: np.ndarray, steps: int = 1000) -> float:
    """Seconds per ``mj_step`` of a scene at ``qpos`` with sleeping off (every body awake).

    This is the reference cost of simulating the scene while things move; with MuJoCo's sleeping
    a resting pile costs much less.
    """
    import mujoco

    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    flags = model.opt.enableflags
    model.opt.enableflags = flags & ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    try:
        mujoco.mj_forward(model, data)
        t0 = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        return (time.perf_counter() - t0) / steps
    finally:
        model.opt.enableflags = flags


def add_segmenter_data_options(parser: argparse.ArgumentParser, max_images: int) -> None:
    """``--weights``, ``--data``, ``--split``, ``--max-images`` and ``--threads`` of the scripts that run
    a segmenter on the first images of a dataset split (see :func:`open_segmenter_data`)."""
    parser.add_argument("--weights", default=None, help="weights file (default: the shipped relook weights)")
    parser.add_argument("--data", default="out/weights_data/sim", help="dataset folder (default out/weights_data/sim)")
    parser.add_argument("--split", default="val", help="split (default val)")
    parser.add_argument("--max-images", type=int, default=max_images, help=f"first N images (default {max_images})")
    parser.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")


def open_segmenter_data(args: argparse.Namespace) -> tuple[Any, Any, range]:
    """``(LearnedPerception, PileDataset, indices of the first --max-images images)`` of the options of
    :func:`add_segmenter_data_options`, with torch's threads set."""
    import torch

    from pilepick.data.dataset import PileDataset
    from pilepick.perception.learned import LearnedPerception

    torch.set_num_threads(args.threads)
    perception = LearnedPerception(args.weights)
    dataset = PileDataset(args.data, split=args.split)
    return perception, dataset, range(min(args.max_images, len(dataset)))


@dataclass
class Step:
    """One pick of a rollout: the state before it (``observation``, ``info``: the ground truth it is
    judged on), what perception made of it, the action, and the env's ``info`` after it."""

    seed: int
    observation: dict
    info: dict
    perceived: Any
    action: np.ndarray
    next_info: dict
    done: bool  # the episode ended with this pick (``next_info["scores"]`` are final)


def rollout(env: Any, perception: Any, policy: Any, first_seed: int, episodes: int) -> Iterator[Step]:
    """Episodes ``first_seed``, ``first_seed + 1``, ... of ``env`` with ``policy`` acting on
    ``perception``, pick by pick (the policy is reset with each episode's seed)."""
    for episode in range(episodes):
        seed = first_seed + episode
        obs, info = env.reset(seed=seed)
        policy.reset(seed)
        done = False
        while not done:
            perceived = perception.perceive(obs, info)
            action = policy.act(obs, perceived)
            next_obs, _, terminated, truncated, next_info = env.step(action)
            done = bool(terminated or truncated)
            yield Step(seed, obs, info, perceived, action, next_info, done)
            obs, info = next_obs, next_info
