"""Tests for the occlusion-weighted RoI sampling (``pilepick.segment.sampling``,
``SegmenterConfig.roi_occlusion_power``)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch
from segment_helpers import tiny_config, two_scenes, write_splits

from pilepick.cli import main
from pilepick.core.errors import InvalidArgumentError
from pilepick.segment.config import LOSS_SETTINGS, SegmenterConfig
from pilepick.segment.masks import OCCLUDED, VISIBLE
from pilepick.segment.model import build_model
from pilepick.segment.sampling import MIN_VISIBLE_FRACTION, instance_weights, sample_rois

torch.set_num_threads(1)


def _label_maps(visible_occluded: list[tuple[int, int]], side: int = 10) -> torch.Tensor:
    """(N, side, side) label maps, instance k with the given numbers of visible and occluded pixels."""
    maps = torch.zeros(len(visible_occluded), side * side, dtype=torch.uint8)
    for k, (vis, occ) in enumerate(visible_occluded):
        maps[k, :vis] = VISIBLE
        maps[k, vis:vis + occ] = OCCLUDED
    return maps.reshape(-1, side, side)


def test_instance_weights_are_the_visible_fraction_to_the_minus_power() -> None:
    maps = _label_maps([(40, 0), (10, 30), (1, 99), (0, 0)])  # fractions 1, 0.25, 0.01, empty
    assert instance_weights(maps, 1.0).tolist() == pytest.approx([1.0, 4.0, 1 / MIN_VISIBLE_FRACTION,
                                                                  1 / MIN_VISIBLE_FRACTION])
    assert instance_weights(maps, 0.5).tolist() == pytest.approx([1.0, 2.0, math.sqrt(20), math.sqrt(20)])
    assert instance_weights(maps, 0.0).tolist() == [1.0, 1.0, 1.0, 1.0]


def _proposals() -> tuple[torch.Tensor, torch.Tensor]:
    """12 positives of instance 0, 2 of instance 1, 6 negatives, 2 ignored."""
    labels = torch.tensor([3] * 12 + [1] * 2 + [0] * 6 + [-1] * 2)
    matched = torch.tensor([0] * 12 + [1] * 2 + [0] * 8)
    return labels, matched


def _shares(weights: list[float], draws: int = 3000) -> torch.Tensor:
    """Mean number of positives of each instance over repeated draws of 4 positives."""
    labels, matched = _proposals()
    torch.manual_seed(0)
    counts = torch.zeros(2)
    for _ in range(draws):
        keep = sample_rois(labels, matched, torch.tensor(weights), batch_size=16, positive_fraction=0.25)
        positive = keep[labels[keep] > 0]
        counts += torch.bincount(matched[positive], minlength=2).float()
    return counts / draws


def test_shares_follow_the_instance_weights_not_the_proposal_counts() -> None:
    equal = _shares([1.0, 1.0])
    assert float(equal[1]) > 1.2  # uniform over the 14 positives would give instance 1 only 4 * 2 / 14 = 0.57
    heavy = _shares([1.0, 20.0])
    assert float(heavy[1]) > 1.9  # nearly both of its positives, every time
    assert float(heavy.sum()) == pytest.approx(4.0)


def test_sample_counts_match_torchvision_and_indices_are_sorted_and_valid() -> None:
    labels, matched = _proposals()
    torch.manual_seed(1)
    keep = sample_rois(labels, matched, torch.tensor([1.0, 5.0]), batch_size=16, positive_fraction=0.25)
    assert torch.equal(keep, keep.sort().values) and len(set(keep.tolist())) == len(keep)
    assert int((labels[keep] > 0).sum()) == 4 and int((labels[keep] == 0).sum()) == 6  # all 6 negatives
    assert not (labels[keep] == -1).any()
    few = sample_rois(labels, matched, torch.tensor([1.0, 5.0]), batch_size=100, positive_fraction=0.5)
    assert int((labels[few] > 0).sum()) == 14  # fewer positives than asked for: all of them


def test_no_positives_samples_negatives_only() -> None:
    labels = torch.tensor([0, 0, 0, -1])
    keep = sample_rois(labels, torch.zeros(4, dtype=torch.int64), torch.zeros(0), batch_size=2, positive_fraction=0.5)
    assert len(keep) == 2 and (labels[keep] == 0).all()


def test_sampling_is_seeded() -> None:
    labels, matched = _proposals()
    draws = []
    for _ in range(2):
        torch.manual_seed(5)
        draws.append(sample_rois(labels, matched, torch.tensor([1.0, 3.0]), 16, 0.25))
    assert torch.equal(*draws)


def test_the_option_changes_only_the_heads_losses_and_leaves_the_default_as_before() -> None:
    scenes = two_scenes()
    images, targets = [s.image() for s in scenes], [s.target() for s in scenes]
    losses = []
    for power in (None, None, 1.0):
        model = build_model(tiny_config(roi_occlusion_power=power), seed=0).train()
        torch.manual_seed(0)
        losses.append(model(images, targets))
    assert all(torch.equal(losses[0][k], losses[1][k]) for k in losses[0])
    assert all(torch.isfinite(v) for v in losses[2].values())
    for key in ("loss_objectness", "loss_rpn_box_reg"):  # the RPN is not touched
        assert torch.equal(losses[2][key], losses[0][key])
    assert any(not torch.equal(losses[2][k], losses[0][k]) for k in ("loss_classifier", "loss_box_reg", "loss_mask"))


def test_a_model_trains_with_the_option() -> None:
    scenes = two_scenes()
    images, targets = [s.image() for s in scenes], [s.target() for s in scenes]
    model = build_model(tiny_config(roi_occlusion_power=0.5), seed=0).train()
    loss = sum(model(images, targets).values())
    loss.backward()
    assert all(p.grad is None or torch.isfinite(p.grad).all() for p in model.parameters())


@pytest.mark.parametrize("power", [-0.5, math.nan, math.inf, True, "1"])
def test_bad_powers_are_named(power: object) -> None:
    with pytest.raises(InvalidArgumentError, match="roi_occlusion_power"):
        SegmenterConfig(num_classes=3, roi_occlusion_power=power)


def test_the_stock_peer_takes_no_power_and_the_power_is_a_loss_setting() -> None:
    with pytest.raises(InvalidArgumentError, match="maskrcnn"):
        SegmenterConfig(num_classes=3, variant="maskrcnn", roi_occlusion_power=1.0)
    assert "roi_occlusion_power" in LOSS_SETTINGS
    config = tiny_config(roi_occlusion_power=1)
    assert config.roi_occlusion_power == 1.0 and SegmenterConfig.from_dict(config.to_dict()) == config
    old = {k: v for k, v in tiny_config().to_dict().items() if k != "roi_occlusion_power"}
    assert SegmenterConfig.from_dict(old).roi_occlusion_power is None


def test_train_command_takes_the_power(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = write_splits(tmp_path / "ellipses", seed=4, train=2, val=1)
    out = tmp_path / "run"
    args = ["train", "--data", str(data), "--out", str(out), "--iters", "1", "--val-every", "1",
            "--base-width", "8", "--rois-per-image", "16", "--threads", "1", "--no-progress"]
    assert main([*args, "--roi-occlusion-power", "0.5"]) == 0
    assert json.loads((out / "train.json").read_text())["model_config"]["roi_occlusion_power"] == 0.5
    capsys.readouterr()
    assert main([*args, "--overwrite", "--roi-occlusion-power", "-1"]) != 0
    assert "roi_occlusion_power must be None or a number >= 0, got -1.0" in capsys.readouterr().err
