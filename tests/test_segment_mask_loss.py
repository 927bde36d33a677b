"""Tests for the 3-class mask loss and its class weights (``SegmenterConfig.mask_class_weights``)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest
import torch
from segment_helpers import tiny_config, two_scenes, write_splits

from pilepick.cli import main
from pilepick.data.dataset import PileDataset
from pilepick.core.errors import InvalidArgumentError
from pilepick.segment.config import SegmenterConfig
from pilepick.segment.heads import _mask_loss
from pilepick.segment.model import build_model
from pilepick.segment.sources import DatasetSource
from pilepick.segment.trainer import TrainConfig, train
from pilepick.segment.step import SGDConfig

torch.set_num_threads(1)


def _hand_ce(logits: list[list[float]], labels: list[int], weights: tuple[float, float, float]) -> float:
    """Weighted-mean cross-entropy of pixels given as rows of 3 logits, written out."""
    num = den = 0.0
    for row, label in zip(logits, labels):
        log_z = math.log(sum(math.exp(v) for v in row))
        num += weights[label] * (log_z - row[label])
        den += weights[label]
    return num / den


def test_weighted_mask_loss_is_the_weighted_mean_over_pixels() -> None:
    # One RoI of 1 x 3 pixels: background, visible, occluded.
    pixels = [[2.0, 0.0, -1.0], [0.5, 1.5, 0.0], [1.0, 0.2, 0.1]]
    labels = [0, 1, 2]
    logits = torch.tensor(pixels).T.reshape(1, 3, 1, 3)
    targets = torch.tensor(labels).reshape(1, 1, 3)
    plain = float(_mask_loss(logits, targets))
    weighted = float(_mask_loss(logits, targets, (1.0, 1.0, 3.0)))
    assert plain == pytest.approx(_hand_ce(pixels, labels, (1, 1, 1)), abs=1e-6)
    assert weighted == pytest.approx(_hand_ce(pixels, labels, (1, 1, 3)), abs=1e-6)
    # The occluded pixel is the worst predicted here, so weighing it more raises the loss.
    assert weighted > plain


def test_weighted_mask_loss_of_no_rois_is_zero_with_a_graph() -> None:
    logits = torch.zeros(0, 3, 4, 4, requires_grad=True)
    loss = _mask_loss(logits, torch.zeros(0, 4, 4, dtype=torch.int64), (1.0, 2.0, 3.0))
    assert float(loss.detach()) == 0.0 and loss.requires_grad


def test_default_weights_leave_the_losses_of_a_model_unchanged() -> None:
    scenes = two_scenes()
    images, targets = [s.image() for s in scenes], [s.target() for s in scenes]
    base = build_model(tiny_config(), seed=0).train()
    same = build_model(tiny_config(mask_class_weights=(1, 1, 1)), seed=0).train()
    heavy = build_model(tiny_config(mask_class_weights=(1, 1, 4)), seed=0).train()
    losses = []
    for model in (base, same, heavy):
        torch.manual_seed(0)  # the same RoI sampling for each
        losses.append(model(images, targets))
    assert all(torch.equal(losses[0][k], losses[1][k]) for k in losses[0])
    for key in ("loss_mask", "loss_mask_relook"):
        assert not torch.equal(losses[2][key], losses[0][key])  # near ln 3 for an untrained model
    for key in ("loss_classifier", "loss_box_reg", "loss_objectness"):  # only the mask terms change
        assert torch.equal(losses[2][key], losses[0][key])


@pytest.mark.parametrize("weights", [(1.0, 1.0), (1.0, 0.0, 1.0), (1.0, -2.0, 1.0), (1.0, math.inf, 1.0),
                                     (True, 1.0, 1.0)])
def test_bad_mask_class_weights_are_named(weights: tuple) -> None:
    with pytest.raises(InvalidArgumentError, match="mask_class_weights"):
        SegmenterConfig(num_classes=3, mask_class_weights=weights)


def test_the_stock_peer_takes_no_mask_class_weights() -> None:
    with pytest.raises(InvalidArgumentError, match="binary"):
        SegmenterConfig(num_classes=3, variant="maskrcnn", mask_class_weights=(1, 1, 2))


def test_weights_round_trip_and_old_configs_read_as_unweighted() -> None:
    config = tiny_config(mask_class_weights=(1, 1, 2))
    assert SegmenterConfig.from_dict(config.to_dict()) == config
    old = {k: v for k, v in tiny_config().to_dict().items() if k != "mask_class_weights"}
    assert SegmenterConfig.from_dict(old).mask_class_weights == (1.0, 1.0, 1.0)


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_splits(tmp_path_factory.mktemp("ellipses"), seed=4, train=2, val=1)


def test_init_may_change_the_loss_settings_but_not_the_model(data: Path, tmp_path: Path) -> None:
    config = TrainConfig(iters=1, batch_size=2, seed=0, sgd=SGDConfig(lr=0.01, warmup_iters=1), val_every=0)
    source = DatasetSource(PileDataset(data, split="train"), 0)
    first = train(tmp_path / "first", tiny_config(), config, source, progress=False)
    weighted = dataclasses.replace(tiny_config(), mask_class_weights=(1.0, 1.0, 2.0), relook_stage1_loss=False)
    result = train(tmp_path / "weighted", weighted, config, source, init=first.last_path, progress=False)
    assert result.iterations == 1
    wider = dataclasses.replace(weighted, mask_channels=16)
    with pytest.raises(InvalidArgumentError, match="mask_channels"):
        train(tmp_path / "wider", wider, config, source, init=first.last_path, progress=False)


def test_train_command_takes_mask_class_weights(data: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    args = ["train", "--data", str(data), "--out", str(out), "--iters", "1", "--val-every", "1",
            "--base-width", "8", "--rois-per-image", "16", "--threads", "1", "--no-progress"]
    assert main([*args, "--mask-class-weights", "1,1,2.5"]) == 0
    record = json.loads((out / "train.json").read_text())
    assert record["model_config"]["mask_class_weights"] == [1.0, 1.0, 2.5]
    with pytest.raises(SystemExit):
        main([*args, "--overwrite", "--mask-class-weights", "1,2"])
