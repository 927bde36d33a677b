"""benchmarks/recall_stages.py (the stages of recall, on hand-made boxes and end to end),
benchmarks/proposals.py (a row per proposal count) and benchmarks/occluded_bias.py (a row per bias),
on a tiny model of ellipse scenes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import torch
from segment_helpers import write_splits

from pilepick.cli import main

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
from recall_stages import object_stages  # noqa: E402


def _target() -> dict:
    """Two objects in a 10 x 10 image: 0 fully visible (box 0-4), 1 with 2 of 8 pixels visible (box 5-9)."""
    vis = torch.zeros(2, 10, 10, dtype=torch.bool)
    occ = torch.zeros(2, 10, 10, dtype=torch.bool)
    vis[0, :4, :4] = True
    vis[1, 5, 5:7] = True
    occ[1, 6:9, 6:8] = True
    return {"boxes": torch.tensor([[0.0, 0.0, 4.0, 4.0], [5.0, 5.0, 9.0, 9.0]]), "labels": torch.tensor([1, 2]),
            "visible_masks": vis, "occluded_masks": occ}


def test_each_stage_needs_the_one_before_it_and_the_right_class() -> None:
    proposals = torch.tensor([[0.0, 0.0, 4.0, 4.0], [5.0, 5.0, 9.0, 9.0]])
    detections = {"boxes": torch.tensor([[0.0, 0.0, 4.0, 4.0], [5.0, 5.0, 9.0, 9.0]]),
                  "labels": torch.tensor([1, 3]), "scores": torch.tensor([0.9, 0.8])}
    stages = object_stages(_target(), proposals, detections, threshold=0.3)
    assert stages == [(3, (True, True, True)), (1, (True, False, False))]  # object 1: 25 % visible, wrong class
    detections["labels"] = torch.tensor([1, 2])
    detections["scores"] = torch.tensor([0.2, 0.8])
    assert object_stages(_target(), proposals, detections, threshold=0.3) == [
        (3, (True, True, False)), (1, (True, True, True))]
    shifted = {**detections, "boxes": detections["boxes"] + 3.0}  # IoU < 0.5 with both
    assert object_stages(_target(), proposals[:0], shifted, threshold=0.3) == [
        (3, (False, False, False)), (1, (False, False, False))]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(data folder, weights) of a model trained one iteration on ellipse scenes."""
    root = tmp_path_factory.mktemp("tiny")
    data = write_splits(root / "ellipses", seed=3, train=2, val=2)
    assert main(["train", "--data", str(data), "--out", str(root / "run"), "--iters", "1", "--val-every", "1",
                 "--base-width", "8", "--rois-per-image", "16", "--threads", "1", "--no-progress"]) == 0
    return data, root / "run" / "best.pt"


def _script(name: str, *args: str) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / name), *args, "--threads", "1"],
                          capture_output=True, text=True, timeout=300, cwd=ROOT / "benchmarks")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc


def test_recall_stages_prints_the_four_bins(tiny_run: tuple[Path, Path]) -> None:
    data, weights = tiny_run
    proc = _script("recall_stages.py", "--weights", str(weights), "--data", str(data), "--max-images", "2")
    rows = [line for line in proc.stdout.splitlines() if line.startswith("| ") and "%" in line[:12]]
    assert [row.split(" | ")[0] for row in rows] == ["| <20%", "| 20-50%", "| 50-80%", "| >=80%"], proc.stdout
    assert "2 images of" in proc.stdout
