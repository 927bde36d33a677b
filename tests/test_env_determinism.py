"""Same seed, same bytes, across processes: the pile's state and the env's observations (and
its scores after a pick) are identical in two fresh interpreters, and differ with the seed."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

SCRIPT = r"""
import hashlib, json, sys
import numpy as np
import pilepick
from pilepick.env.pilepick_env import PilePickEnv
from pilepick.sim.pile import make_pile

def run(seed):
    out = {}
    pile = make_pile(seed, 6)
    out["pile_qpos"] = hashlib.sha256(np.ascontiguousarray(pile.scene.data.qpos).tobytes()).hexdigest()
    env = PilePickEnv(robot="floating", num_objects=4, width=64, height=48)
    obs, info = env.reset(seed=seed)
    def digest(obs):
        return {k: hashlib.sha256(np.ascontiguousarray(obs[k]).tobytes()).hexdigest()
                for k in ("rgb", "depth", "bin_mask")} | {"target": int(obs["target"])}
    out["reset"] = digest(obs)
    truth = info["ground_truth"]
    out["truth"] = [hashlib.sha256(np.ascontiguousarray(m).tobytes()).hexdigest() for m in (truth.visible, truth.occluded)]
    obs, reward, terminated, truncated, info = env.step(np.array([24, 32]))
    out["step"] = digest(obs)
    out["scores"] = {k: v for k, v in info["scores"].items()}
    out["reward"] = reward
    env.close()
    return out
print(json.dumps({seed: run(int(seed)) for seed in sys.argv[1:]}, sort_keys=True))
"""


def _start() -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", SCRIPT, "3", "4"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _result(proc: subprocess.Popen) -> dict:
    try:
        out, err = proc.communicate(timeout=240)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    assert proc.returncode == 0, err[-2000:]
    return json.loads(out.strip().splitlines()[-1])


@pytest.mark.timeout(600)
def test_same_seed_same_pile_and_observation_bytes_in_two_processes():
    procs = [_start(), _start()]  # two fresh interpreters at once
    first, second = (_result(p) for p in procs)
    assert first == second
    same, other = first["3"], first["4"]
    assert same["pile_qpos"] != other["pile_qpos"]
    assert same["reset"]["rgb"] != other["reset"]["rgb"] and same["reset"]["depth"] != other["reset"]["depth"]
    assert same["scores"]["num_picks"] == 1
