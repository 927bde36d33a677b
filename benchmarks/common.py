"""Helpers shared by the benchmark scripts (imported from the scripts' folder)."""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np


def raw_step_time(model: mujoco.MjModel, qpos: np.ndarray, steps: int = 1000) -> float:
    """Seconds per ``mj_step`` of a scene at ``qpos`` with sleeping off (every body awake).

    This is the reference cost of simulating the scene while things move; with MuJoCo's sleeping
    a resting pile costs much less.
    """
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
    """``--weights``, ``--data``, ``--split`` and ``--max-images`` of the scripts that run a segmenter
    on the first images of a dataset split."""
    parser.add_argument("--weights", default=None, help="weights file (default: the shipped relook weights)")
    parser.add_argument("--data", default="out/weights_data/sim", help="dataset folder (default out/weights_data/sim)")
    parser.add_argument("--split", default="val", help="split (default val)")
    parser.add_argument("--max-images", type=int, default=max_images, help=f"first N images (default {max_images})")
