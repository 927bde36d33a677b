"""Tests for pilepick.segment.widen: a wider trunk or res5 started from narrower weights."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from segment_helpers import tiny_config, write_splits

from pilepick.cli import main
from pilepick.core.errors import InvalidArgumentError
from pilepick.segment.config import SegmenterConfig
from pilepick.segment.factory import build_segmenter
from pilepick.segment.model import OcclusionMaskRCNN
from pilepick.segment.weights import load_weights
from pilepick.segment.widen import widen_state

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


def widened(model: OcclusionMaskRCNN, seed: int = 1, **wider: int) -> tuple[OcclusionMaskRCNN, dict]:
    wide = OcclusionMaskRCNN(model.config.replace(**wider)).eval()
    state = {k: v.clone() for k, v in model.state_dict().items()}
    assert widen_state(wide, state, torch.Generator().manual_seed(seed))
    wide.load_state_dict(state)
    return wide, state


def res5_width(model: OcclusionMaskRCNN) -> int:
    return model.roi_heads.res5[-1].bn2.num_channels


@pytest.mark.parametrize("wider", [dict(res5_channels=128), dict(res5_channels=192), dict(base_width=16),
                                   dict(base_width=16, res5_channels=64), dict(base_width=32, res5_channels=256)])
def test_the_wider_model_computes_the_narrow_ones_detections(wider: dict) -> None:
    narrow = trained_like(tiny_config())  # base width 8, res5 64 channels
    wide, _ = widened(narrow, **wider)
    assert res5_width(wide) == wider.get("res5_channels", 8 * wider.get("base_width", 8))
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
    _, state = widened(narrow, seed=1, base_width=16)
    old = narrow.state_dict()
    cls = state["roi_heads.box_predictor.cls_score.weight"]  # (K + 1, 2 C): reads res5's channels
    assert not torch.equal(cls[:, 0::2], cls[:, 1::2])
    torch.testing.assert_close(cls[:, 0::2] + cls[:, 1::2], old["roi_heads.box_predictor.cls_score.weight"])
    norm = state["roi_heads.res5.1.bn2.weight"]
    assert torch.equal(norm[0::2], norm[1::2]) and torch.equal(norm[0::2], old["roi_heads.res5.1.bn2.weight"])
    conv1 = state["backbone.0.weight"]  # reads the RGB image, which is not widened
    assert torch.equal(conv1[0::2], old["backbone.0.weight"])
    relook = state["roi_heads.relook_conv.weight"]  # the density map's 3 channels, then the C4 features
    assert torch.equal(relook[0::2, :3], old["roi_heads.relook_conv.weight"][:, :3])
    torch.testing.assert_close(relook[0::2, 3::2] + relook[0::2, 4::2], old["roi_heads.relook_conv.weight"][:, 3:])
    again = widened(narrow, seed=1, base_width=16)[1]
    other = widened(narrow, seed=2, base_width=16)[1]
    assert all(torch.equal(state[k], again[k]) for k in state)
    assert not torch.equal(state["roi_heads.mask_deconv.weight"], other["roi_heads.mask_deconv.weight"])


def test_a_width_that_is_no_multiple_or_changes_the_groups_is_refused() -> None:
    narrow = OcclusionMaskRCNN(tiny_config())  # res5: 64 channels, 32 groups
    state = narrow.state_dict()
    odd = OcclusionMaskRCNN(tiny_config(res5_channels=96))
    with pytest.raises(InvalidArgumentError, match="integer factor.*64.*96"):
        widen_state(odd, dict(state), torch.Generator())
    mixed = OcclusionMaskRCNN(tiny_config(res5_channels=48))  # 16 groups of 3
    doubled = OcclusionMaskRCNN(tiny_config(res5_channels=96))  # 32 groups of 3: two old groups each
    with pytest.raises(InvalidArgumentError, match="16 GroupNorm groups of 3 channels to 32 of 3"):
        widen_state(doubled, dict(mixed.state_dict()), torch.Generator())
    stock = build_segmenter(tiny_config("maskrcnn", base_width=16))
    with pytest.raises(InvalidArgumentError, match="StockMaskRCNN"):
        widen_state(stock, build_segmenter(tiny_config("maskrcnn")).state_dict(), torch.Generator())
    same = {k: v.clone() for k, v in state.items()}
    assert widen_state(narrow, same, torch.Generator()) == []
    assert all(torch.equal(same[k], state[k]) for k in state)


@pytest.mark.parametrize("value", [0, -8, 2.5, "wide"])
def test_res5_channels_must_be_a_positive_int(value: object) -> None:
    with pytest.raises(InvalidArgumentError, match="res5_channels"):
        SegmenterConfig.cpu(3, res5_channels=value)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="multiple of 4.*1030"):
        SegmenterConfig.paper(3, res5_channels=1030)
    with pytest.raises(InvalidArgumentError, match="maskrcnn peer"):
        SegmenterConfig.cpu(3, variant="maskrcnn", res5_channels=512)


def test_the_default_width_is_the_trunks_and_keeps_the_seeded_initialisation() -> None:
    torch.manual_seed(0)
    default = OcclusionMaskRCNN(tiny_config())
    torch.manual_seed(0)
    explicit = OcclusionMaskRCNN(tiny_config(res5_channels=64))
    assert res5_width(default) == 64
    assert all(torch.equal(a, b) for a, b in zip(default.state_dict().values(), explicit.state_dict().values()))


def test_train_init_from_narrower_weights_trains_the_wider_model_and_records_it(tmp_path: Path) -> None:
    data = write_splits(tmp_path / "data", seed=3, train=4, val=2)
    args = ["train", "--data", str(data), "--iters", "1", "--val-every", "1", "--base-width", "8",
            "--threads", "1", "--no-progress"]
    assert main([*args, "--out", str(tmp_path / "narrow")]) == 0
    assert main([*args, "--init", str(tmp_path / "narrow" / "last.pt"), "--res5-channels", "128",
                 "--out", str(tmp_path / "wide")]) == 0
    record = json.loads((tmp_path / "wide" / "train.json").read_text())
    assert record["init"]["widened_from"] == {"res5_channels": None} and record["init"]["reinitialised"] == []
    model, saved, _ = load_weights(tmp_path / "wide" / "last.pt")
    assert saved.res5_channels == 128 and model.roi_heads.box_predictor.cls_score.in_features == 128


def test_widening_and_new_classes_at_once_are_refused(tmp_path: Path) -> None:
    from pilepick.segment.init_weights import load_init
    from pilepick.segment.weights import save_weights

    path = save_weights(tmp_path / "narrow.pt", OcclusionMaskRCNN(tiny_config()))  # 3 classes
    wider = OcclusionMaskRCNN(SegmenterConfig.from_dict({**tiny_config(res5_channels=128).to_dict(), "num_classes": 7}))
    with pytest.raises(InvalidArgumentError, match=r"other classes \(3, the model 7\).*res5_channels"):
        load_init(wider, wider.config, path)
