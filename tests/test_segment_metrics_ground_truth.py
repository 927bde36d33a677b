"""The metric end to end: the ground truth written as predictions scores paper mPQ 1 on sim piles.

The user's path: ``pilepick dataset sim``, every ground-truth instance with a visible pixel
written as a score-1 prediction in the COCO results format, ``pilepick eval --predictions``.
The piles hold wholly hidden objects (no visible pixel), which no prediction of visible masks
can match: the metric ignores them, so a perfect prediction scores 1.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from pilepick.cli import main
from pilepick.core.instance import Instance
from pilepick.data.dataset import PileDataset
from pilepick.segment.evaluation import ImagePredictions
from pilepick.segment.matching import AUTHORS_EMPTY_IOU
from pilepick.segment.results_file import write_predictions

pytestmark = pytest.mark.filterwarnings("ignore:__array__ implementation:DeprecationWarning")


@pytest.fixture(scope="module")
def piles(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, PileDataset]:
    """The issue's piles (4 sim piles, seed 2718: the test split holds wholly hidden objects) and
    their ground truth with a visible pixel as predictions."""
    root = tmp_path_factory.mktemp("gt_as_pred")
    data = root / "sim"
    assert main(["dataset", "sim", "--num-scenes", "4", "--seed", "2718", "--out", str(data), "--no-depth",
                 "--no-progress"]) == 0
    test = PileDataset(data, split="test")
    images, ids = [], []
    for k in range(len(test)):
        record = test.record(k)
        gt = list(record.instances)
        pred = [Instance(g.class_id, g.visible, g.occluded, score=1.0) for g in gt if g.visible.any()]
        images.append(ImagePredictions(gt=gt, pred=pred))
        ids.append(int(record.id))
    predictions = root / "predictions.json"
    write_predictions(predictions, images, ids)
    return data, predictions, test


def _eval(data: Path, predictions: Path, out: Path, *extra: str) -> dict:
    assert main(["eval", "--predictions", str(predictions), "--data", str(data), "--split", "test",
                 "--settings", "score_threshold=0.5", "--out", str(out), "--no-progress", *extra]) == 0
    return json.loads(out.read_text())


def test_ground_truth_as_predictions_scores_paper_mpq_one(piles, tmp_path: Path) -> None:
    data, predictions, test = piles
    hidden = sum(not inst.visible.any() for k in range(len(test)) for inst in test.record(k).instances)
    assert hidden >= 1  # the case the metric must ignore (4 of the 10 objects of this test image)
    scores = _eval(data, predictions, tmp_path / "paper.json")
    assert scores["mpq"] == 1.0 and scores["msq"] == 1.0 and scores["mdq"] == 1.0
    assert scores["map"] == pytest.approx(1.0) and scores["voc_ap50_amodal"] == pytest.approx(1.0)
    assert all(c["fn"] == 0 and c["fp"] == 0 for c in scores["classes"])


def test_ground_truth_as_predictions_scores_the_authors_known_value(piles, tmp_path: Path) -> None:
    """The authors' SQ is the mean of the visible and occluded IoUs, and two empty occluded masks
    agree at 0.5 there: each unoccluded object scores 0.75, each occluded one 1, and mPQ is the
    mean over classes of their objects' mean."""
    data, predictions, test = piles
    per_class: dict[int, list[float]] = defaultdict(list)
    for k in range(len(test)):
        for inst in test.record(k).instances:
            if inst.visible.any():
                per_class[inst.class_id].append(1.0 if inst.occluded.any() else (1.0 + AUTHORS_EMPTY_IOU) / 2)
    expected = float(np.mean([np.mean(v) for v in per_class.values()]))
    assert expected < 1.0
    scores = _eval(data, predictions, tmp_path / "authors.json", "--variant", "authors")
    assert scores["mpq"] == pytest.approx(expected) and scores["mdq"] == 1.0
