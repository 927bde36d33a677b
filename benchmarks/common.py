"""Helpers shared by the benchmark scripts (imported from the scripts' folder)."""

from __future__ import annotations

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
