"""Tests for pilepick.segment.widen: a wider res5 started from narrower weights."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from segment_helpers import tiny_config, write_splits

from pilepick.cli import main
from pilepick.errors import InvalidArgumentError
from pilepick.segment.config import SegmenterConfig
from pilepick.segment.model import OcclusionMaskRCNN
from pilepick.segment.weights import load_weights
from pilepick.segment.widen import widen_res5

torch.set_num_threads(2)


def trained_like(config: SegmenterConfig, seed: int = 0) -> OcclusionMaskRCNN:
    """A model with non-trivial norm affines and mask logits, as trained weights have."""
    torch.manual_seed(seed)
    model = OcclusionMaskRCNN(config).eval()
    with torch.no_grad():
        for module in model.modules():
            if isinstance(module, torch.nn.GroupNorm):
                module.weight.normal_(1.0, 0.2)
                module.bias.normal_(0.0, 0.2)
        for layer in (model.roi_heads.mask_logits, model.roi_heads.relook_logits):
            layer.weight.normal_(0.0, 0.05)
    return model


def widened(model: OcclusionMaskRCNN, factor: int, seed: int = 1) -> tuple[OcclusionMaskRCNN, dict]:
    config = model.config.replace(res5_channels=factor * model.roi_heads.res5[-1].bn2.num_channels)
    wide = OcclusionMaskRCNN(config).eval()
    state = {k: v.clone() for k, v in model.state_dict().items()}
    assert widen_res5(wide, state, torch.Generator().manual_seed(seed)) == factor
    wide.load_state_dict(state)
    return wide, state


@pytest.mark.parametrize("factor", [2, 3])
def test_the_wider_model_computes_the_narrow_ones_detections(factor: int) -> None:
    narrow = trained_like(tiny_config())
    wide, _ = widened(narrow, factor)
    assert wide.roi_heads.res5[-1].bn2.num_channels == factor * narrow.roi_heads.res5[-1].bn2.num_channels
    images = [torch.rand(3, 64, 64, generator=torch.Generator().manual_seed(4))]
    with torch.no_grad():
        a, b = narrow(images)[0], wide(images)[0]
    assert len(a["scores"]) > 0 and torch.equal(a["labels"], b["labels"])
    torch.testing.assert_close(b["scores"], a["scores"], atol=1e-5, rtol=0)
    torch.testing.assert_close(b["boxes"], a["boxes"], atol=1e-3, rtol=0)
    for key in ("visible_masks", "occluded_masks"):  # a pixel on a 0.5 boundary may flip
        assert (a[key] != b[key]).float().mean() < 1e-3


def test_the_copies_differ_only_in_their_outgoing_weights_and_the_seed_fixes_them() -> None:
    narrow = trained_like(tiny_config())
    _, state = widened(narrow, 2, seed=1)
    old = narrow.state_dict()
    cls = state["roi_heads.box_predictor.cls_score.weight"]  # (K + 1, 2 C): reads res5's channels
    assert not torch.equal(cls[:, 0::2], cls[:, 1::2])
    torch.testing.assert_close(cls[:, 0::2] + cls[:, 1::2], old["roi_heads.box_predictor.cls_score.weight"])
    norm = state["roi_heads.res5.1.bn2.weight"]
    assert torch.equal(norm[0::2], norm[1::2]) and torch.equal(norm[0::2], old["roi_heads.res5.1.bn2.weight"])
    conv1 = state["roi_heads.res5.0.conv1.weight"]  # reads the C4 map, which is not widened
    assert torch.equal(conv1[0::2], old["roi_heads.res5.0.conv1.weight"])
    again = widened(narrow, 2, seed=1)[1]
    other = widened(narrow, 2, seed=2)[1]
    assert all(torch.equal(state[k], again[k]) for k in state)
    assert not torch.equal(state["roi_heads.mask_deconv.weight"], other["roi_heads.mask_deconv.weight"])


def test_a_width_that_is_no_multiple_or_changes_the_groups_is_refused() -> None:
    narrow = OcclusionMaskRCNN(tiny_config())  # res5: 64 channels, 32 groups
    state = narrow.state_dict()
    odd = OcclusionMaskRCNN(tiny_config(res5_channels=96))
    with pytest.raises(InvalidArgumentError, match="integer factor.*64.*96"):
        widen_res5(odd, dict(state), torch.Generator())
    small = OcclusionMaskRCNN(tiny_config(base_width=2))  # res5: 16 channels, 16 groups
    doubled = OcclusionMaskRCNN(tiny_config(base_width=2, res5_channels=32))  # 32 groups
    with pytest.raises(InvalidArgumentError, match="16 GroupNorm groups to 32"):
        widen_res5(doubled, dict(small.state_dict()), torch.Generator())
    same = {k: v.clone() for k, v in state.items()}
    assert widen_res5(narrow, same, torch.Generator()) == 1
    assert all(torch.equal(same[k], state[k]) for k in state)


@pytest.mark.parametrize("value", [0, -8, 2.5, "wide"])
def test_res5_channels_must_be_a_positive_int(value: object) -> None:
    with pytest.raises(InvalidArgumentError, match="res5_channels"):
        SegmenterConfig.cpu(3, res5_channels=value)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="multiple of 4.*1030"):
        SegmenterConfig.paper(3, res5_channels=1030)


def test_the_default_width_is_the_trunks_and_keeps_the_seeded_initialisation() -> None:
    torch.manual_seed(0)
    default = OcclusionMaskRCNN(tiny_config())
    torch.manual_seed(0)
    explicit = OcclusionMaskRCNN(tiny_config(res5_channels=64))
    assert default.roi_heads.res5[-1].bn2.num_channels == 64
    assert all(torch.equal(a, b) for a, b in zip(default.state_dict().values(), explicit.state_dict().values()))


def test_train_init_from_narrower_weights_trains_the_wider_model_and_records_it(tmp_path: Path) -> None:
    data = write_splits(tmp_path / "data", seed=3, train=4, val=2)
    args = ["train", "--data", str(data), "--iters", "1", "--val-every", "1", "--base-width", "8",
            "--threads", "1", "--no-progress"]
    assert main([*args, "--out", str(tmp_path / "narrow")]) == 0
    assert main([*args, "--init", str(tmp_path / "narrow" / "last.pt"), "--res5-channels", "128",
                 "--out", str(tmp_path / "wide")]) == 0
    record = json.loads((tmp_path / "wide" / "train.json").read_text())
    assert record["init"]["res5_widened"] == 2 and record["init"]["reinitialised"] == []
    model, saved, _ = load_weights(tmp_path / "wide" / "last.pt")
    assert saved.res5_channels == 128 and model.roi_heads.box_predictor.cls_score.in_features == 128
