"""pilepick.segment.recall_stages: the stages on hand-made boxes, the recorder on a tiny model, and
``pilepick eval --recall-stages``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from segment_helpers import H, W, make_scene, tiny_config, write_splits

from pilepick.cli import main
from pilepick.core.errors import InvalidArgumentError
from pilepick.core.instance import Instance
from pilepick.segment.breakdown import VISIBLE_BINS
from pilepick.segment.model import build_model
from pilepick.segment.recall_stages import HIDDEN_LABEL, ImageDetections, StageRecorder, object_stages, recall_stages
from pilepick.segment.weights import save_weights


def _gt() -> list[Instance]:
    """In a 10 x 10 image: object 0 (class 1) fully visible, box (0, 0, 4, 4); object 1 (class 2) with
    2 of 8 pixels visible, amodal box (5, 5, 8, 9); object 2 (class 3) wholly hidden, box (0, 6, 3, 9)."""
    vis, occ = np.zeros((3, 10, 10), bool), np.zeros((3, 10, 10), bool)
    vis[0, :4, :4] = True
    vis[1, 5, 5:7] = True
    occ[1, 6:9, 6:8] = True
    occ[2, 6:9, 0:3] = True
    return [Instance(c, v, o) for c, v, o in zip((1, 2, 3), vis, occ)]


BOXES = torch.tensor([[0.0, 0.0, 4.0, 4.0], [5.0, 5.0, 8.0, 9.0], [0.0, 6.0, 3.0, 9.0]])


def _seen(proposals: torch.Tensor, labels: list[int], scores: list[float], boxes: torch.Tensor = BOXES
          ) -> ImageDetections:
    return ImageDetections(proposals, boxes, torch.tensor(labels), torch.tensor(scores))


def test_each_stage_needs_its_box_the_right_class_and_the_score():
    stages = object_stages(_gt(), _seen(BOXES, [1, 3, 3], [0.9, 0.8, 0.2]), threshold=0.3)
    # object 1 (25 % visible): proposed, but its only covering detection is of another class
    assert stages == [(3, (True, True, True)), (1, (True, False, False)), (None, (True, True, False))]
    assert object_stages(_gt(), _seen(BOXES, [1, 2, 3], [0.2, 0.8, 0.9]), threshold=0.3) == [
        (3, (True, True, False)), (1, (True, True, True)), (None, (True, True, True))]
    shifted = _seen(BOXES[:0], [1, 2, 3], [0.9, 0.9, 0.9], boxes=BOXES + 3.0)  # IoU < 0.5 with every object
    assert object_stages(_gt(), shifted, threshold=0.3) == [(3, (False, False, False)), (1, (False, False, False)),
                                                            (None, (False, False, False))]


def test_the_rows_count_each_bin_and_the_hidden_objects_apart():
    gt = _gt()
    stages = recall_stages([gt, gt[:2]], [_seen(BOXES, [1, 3, 3], [0.9, 0.8, 0.2]),
                                          _seen(BOXES[:1], [1, 2, 3], [0.9, 0.9, 0.9])], threshold=0.3)
    assert [b.label for b in stages.bins] == [label for label, _, _ in VISIBLE_BINS]
    by_label = {b.label: b for b in (*stages.bins, stages.hidden)}
    assert (by_label["20-50%"].objects, by_label["20-50%"].proposal, by_label["20-50%"].detected,
            by_label["20-50%"].scored) == (2, 1, 1, 1)  # image 2: no proposal, yet a covering detection
    assert (by_label[">=80%"].objects, by_label[">=80%"].scored) == (2, 2)
    assert (stages.hidden.label, stages.hidden.objects, stages.hidden.scored) == (HIDDEN_LABEL, 1, 0)
    assert by_label["<20%"].shares() is None and stages.images == 2
    table = stages.table()
    assert "| 20-50% | 2 | 50 % | 50 % | 50 % |" in table and "| <20% | 0 | - | - | - |" in table
    assert f"| {HIDDEN_LABEL} | 1 | 100 % | 100 % | 0 % |" in table
    assert json.loads(json.dumps(stages.to_dict()))["hidden"]["objects"] == 1
    with pytest.raises(InvalidArgumentError, match="2 images of ground truth but 1"):
        recall_stages([gt, gt], [_seen(BOXES, [1], [0.9], BOXES[:1])], threshold=0.3)


def test_the_recorder_reads_the_proposals_in_the_images_pixels_and_the_detections():
    torch.manual_seed(0)
    model = build_model(tiny_config(min_size=2 * H, max_size=2 * W), seed=0).eval()  # the model works at 2x
    image = make_scene(np.random.default_rng(1)).image()
    with torch.no_grad(), StageRecorder(model) as recorder:
        (det,) = model([image])
    (seen,) = recorder.images
    assert len(seen.proposals) > 0 and seen.proposals.shape[1] == 4
    assert float(seen.proposals.max()) <= W + 1e-3  # mapped back from the 128 x 128 frame
    assert torch.equal(seen.boxes, det["boxes"].float()) and torch.equal(seen.labels, det["labels"])
    with torch.no_grad():
        model([image])
    assert len(recorder.images) == 1  # detached on leaving the block


@pytest.fixture(scope="module")
def untrained(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(ellipse dataset with a val split, weights of an untrained tiny model)."""
    root = tmp_path_factory.mktemp("stages")
    data = write_splits(root / "ellipses", seed=3, train=1, val=2)
    weights = save_weights(root / "w.pt", build_model(tiny_config(), seed=0))
    return data, weights


def test_eval_recall_stages_prints_and_writes_the_rows(untrained: tuple[Path, Path],
                                                       capsys: pytest.CaptureFixture[str]):
    data, weights = untrained
    common = ["eval", "--weights", str(weights), "--data", str(data), "--split", "val", "--threads", "1",
              "--no-progress"]
    assert main([*common, "--recall-stages", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    stages = report["recall_stages"]
    assert stages["images"] == 2 and stages["score_threshold"] == report["score_threshold"]
    # the same objects in the same bins as the recall breakdown beside it
    assert [b["objects"] for b in stages["bins"]] == [b["num_gt"] for b in report["recall_by_visible"]]
    assert stages["hidden"]["objects"] == report["wholly_hidden"]["num_gt"]
    assert sum(b["objects"] for b in stages["bins"]) > 0
    assert main([*common, "--recall-stages", "--max-images", "1"]) == 0
    text = capsys.readouterr().out
    assert "recall stages on 1 images" in text and f"| {HIDDEN_LABEL} |" in text
    assert main(common) == 0 and "recall stages" not in capsys.readouterr().out


def test_eval_recall_stages_needs_weights(untrained: tuple[Path, Path], tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]):
    data, _ = untrained
    predictions = tmp_path / "p.json"
    predictions.write_text("[]")
    assert main(["eval", "--predictions", str(predictions), "--data", str(data), "--split", "val",
                 "--recall-stages"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--recall-stages needs --weights" in err and len(err.splitlines()) == 1
