"""Precision of the forward pass: the named choices, autocast on and off, float32 where it matters."""

from __future__ import annotations

import warnings

import pytest
import torch

from pilepick.core.errors import InvalidArgumentError
from pilepick.segment.model import build_model
from pilepick.segment import precision
from pilepick.segment.precision import PRECISIONS, SlowPrecisionWarning, autocast, check_precision

from segment_helpers import two_scenes, tiny_config


def test_precisions_are_checked_by_name() -> None:
    assert PRECISIONS == ("fp32", "bf16")
    assert check_precision("bf16") == "bf16"
    with pytest.raises(InvalidArgumentError, match="'half'"):
        check_precision("half")
    with pytest.raises(InvalidArgumentError, match="precision"):
        autocast("fp16", "cpu")


def test_autocast_lowers_matrix_products_only_for_bf16() -> None:
    a = torch.ones(4, 4)
    with autocast("bf16", "cpu"):
        assert (a @ a).dtype == torch.bfloat16
    with autocast("fp32", "cpu"):
        assert (a @ a).dtype == torch.float32


def test_bf16_without_native_support_warns_that_it_is_slow(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(precision, "bf16_supported", lambda device="cpu": False)
    with pytest.warns(SlowPrecisionWarning, match="emulated.*fp32"):
        with autocast("bf16", "cpu"):
            pass
    monkeypatch.setattr(precision, "bf16_supported", lambda device="cpu": True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with autocast("bf16", "cpu"), autocast("fp32", "cpu"):
            pass


def test_proposals_and_box_outputs_stay_float32_under_bf16() -> None:
    """bf16 box corners would be rounded to 2 px beyond x = 256; objectness in bf16 ties."""
    scenes = two_scenes()
    model = build_model(tiny_config(), seed=0).eval()
    seen = {}
    model.rpn.register_forward_hook(lambda module, args, out: seen.update(proposals=out[0]))
    with torch.no_grad(), autocast("bf16", "cpu"):
        batch, _ = model.transform([scenes[0].image()])
        features = model.backbone(batch.tensors)
        objectness, deltas = model.rpn.head([features])
        logits, box_deltas = model.roi_heads.box_outputs(model.roi_heads.res5(torch.randn(3, features.shape[1], 7, 7)))
        (out,) = model([scenes[0].image()])
    assert features.dtype == torch.bfloat16  # the trunk did run in bf16
    assert objectness[0].dtype == deltas[0].dtype == torch.float32
    assert logits.dtype == box_deltas.dtype == torch.float32
    assert all(p.dtype == torch.float32 for p in seen["proposals"])
    assert out["boxes"].dtype == out["scores"].dtype == torch.float32
