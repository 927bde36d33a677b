"""Tests for pilepick.segment.stock (torchvision's stock Mask R-CNN peer) and the model factory."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from segment_helpers import make_scene, tiny_config, write_dataset

from pilepick.cli import main
from pilepick.core.errors import InvalidArgumentError
from pilepick.perception.registry import check_perception, make_perception
from pilepick.segment.factory import build_segmenter
from pilepick.segment.model import OcclusionMaskRCNN
from pilepick.segment.stock import StockMaskRCNN, stock_target
from pilepick.segment.step import SGDConfig, make_sgd, train_step
from pilepick.segment.weights import load_weights, save_weights

torch.set_num_threads(2)


def test_factory_builds_the_class_of_the_variant_deterministically() -> None:
    stock = build_segmenter(tiny_config("maskrcnn"), seed=3)
    assert isinstance(stock, StockMaskRCNN) and isinstance(build_segmenter(tiny_config("relook")), OcclusionMaskRCNN)
    again = build_segmenter(tiny_config("maskrcnn"), seed=3)
    assert all(torch.equal(a, b) for a, b in zip(stock.state_dict().values(), again.state_dict().values()))
    with pytest.raises(InvalidArgumentError, match="maskrcnn"):
        StockMaskRCNN(tiny_config("relook"))


def test_stock_target_uses_visible_masks_and_drops_hidden_instances() -> None:
    visible = torch.zeros(3, 8, 8, dtype=torch.bool)
    visible[0, 1:3, 2:5] = True
    visible[2, 6, 7] = True  # one pixel
    target = {"labels": torch.tensor([1, 2, 3]), "visible_masks": visible,
              "occluded_masks": torch.zeros_like(visible), "boxes": torch.zeros(3, 4)}
    out = stock_target(target)
    assert out["labels"].tolist() == [1, 3]
    assert out["boxes"].tolist() == [[2.0, 1.0, 5.0, 3.0], [7.0, 6.0, 8.0, 7.0]]
    assert out["masks"].dtype == torch.uint8 and out["masks"].shape == (2, 8, 8)


def test_tiny_stock_model_overfits_and_predicts_visible_masks_only(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    scenes = [make_scene(rng) for _ in range(2)]
    model = build_segmenter(tiny_config("maskrcnn"), seed=0)
    optimizer = make_sgd(model, SGDConfig(lr=0.01, warmup_iters=1))
    images, targets = [s.image() for s in scenes], [s.target() for s in scenes]
    first = train_step(model, optimizer, images, targets)
    assert {"loss_mask", "loss_classifier", "loss_objectness"} <= set(first)
    for _ in range(20):
        last = train_step(model, optimizer, images, targets)
    assert last["loss"] < 0.7 * first["loss"]
    model.eval()
    (det,) = model([images[0]])
    assert det["visible_masks"].dtype == torch.bool and det["visible_masks"].shape[1:] == (64, 64)
    assert not det["occluded_masks"].any()
    path = save_weights(tmp_path / "stock.pt", model, metadata={"note": "tiny"})
    loaded, config, _ = load_weights(path)
    assert isinstance(loaded, StockMaskRCNN) and config.variant == "maskrcnn"
    (again,) = loaded([images[0]])
    assert torch.equal(again["scores"], det["scores"])
    # as a perception: the same detections, visible masks only, so no occlusion edge at all
    perception = make_perception("maskrcnn", weights=str(path), score_threshold=0.05)
    perceived = perception.perceive({"rgb": scenes[0].rgb}, {})
    assert perception.name == "maskrcnn" and len(perceived.instances) == int((det["scores"] >= 0.05).sum())
    assert all(not inst.occluded.any() for inst in perceived.instances)
    assert all(not perceived.status.occluders(i) for i in range(len(perceived.instances)))
    with pytest.raises(InvalidArgumentError, match="needs weights"):
        check_perception("maskrcnn")
    relook = save_weights(tmp_path / "relook.pt", build_segmenter(tiny_config("relook"), seed=0))
    with pytest.raises(InvalidArgumentError, match="holds a 'relook' model"):
        make_perception("maskrcnn", weights=str(relook))


def test_train_command_trains_the_stock_model(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    write_dataset(tmp_path / "data" / "train", [make_scene(rng) for _ in range(2)])
    write_dataset(tmp_path / "data" / "val", [make_scene(rng) for _ in range(1)])
    assert main(["train", "--model", "maskrcnn", "--data", str(tmp_path / "data"), "--out", str(tmp_path / "run"),
                 "--iters", "2", "--warmup", "1", "--val-every", "2", "--threads", "1", "--no-progress"]) == 0
    model, config, metadata = load_weights(tmp_path / "run" / "best.pt")
    assert isinstance(model, StockMaskRCNN) and config.variant == "maskrcnn"
