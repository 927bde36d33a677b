"""Tests for the instance occlusion segmentation models (pilepick.segment.model and helpers)."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pytest
import torch
import torchvision

from pilepick.data.records import ImageRecord, InstanceRecord
from pilepick.data.dataset import image_to_tensor, record_to_target
from pilepick.core.errors import AssetFileError, CorruptFileError, InvalidArgumentError
from pilepick.perception.base import Perceived
from pilepick.perception.learned import predict_perceived
from pilepick.segment.backbone import _narrow_resnet, build_resnet_parts, count_parameters, norm_layer_factory
from pilepick.segment.config import SegmenterConfig
from pilepick.segment.masks import instance_density_map, mask_targets, paste_mask_labels
from pilepick.core.instance import Instance
from pilepick.segment.metrics import evaluate
from pilepick.segment.model import OcclusionMaskRCNN, build_model, predict_image, target_from_masks
from pilepick.segment.step import train_step
from pilepick.segment.weights import load_weights, save_weights

torch.set_num_threads(2)

from segment_helpers import COLORS, H, W, Scene, make_scene, tiny_config, two_scenes  # noqa: E402


def predictions(out: dict[str, torch.Tensor], min_score: float = 0.5) -> list[Instance]:
    keep = out["scores"] >= min_score
    return [Instance(int(c), v.numpy(), o.numpy(), float(s)) for c, v, o, s in zip(
        out["labels"][keep], out["visible_masks"][keep], out["occluded_masks"][keep], out["scores"][keep])]


@dataclass
class Trained:
    model: OcclusionMaskRCNN
    scenes: list[Scene]
    losses: list[float]


def overfit(precision: str) -> Trained:
    """The relook model overfit to two images: Adam, lr 1e-2 (10-step warm-up), 150 steps, on one
    thread (torch's sums depend on the thread count, and other test modules set it at import: one
    thread gives the same model alone and in the full run)."""
    scenes = two_scenes()
    images, targets = [s.image() for s in scenes], [s.target() for s in scenes]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.manual_seed(0)
        model = build_model(tiny_config(), seed=0)
        optimizer = torch.optim.Adam(model.parameters(), lr=1e-2)
        losses = [train_step(model, optimizer, images, targets, lr=1e-2 * min(1.0, (it + 1) / 10),
                             precision=precision)["loss"]
                  for it in range(150)]
    finally:
        torch.set_num_threads(threads)
    model.eval()
    return Trained(model, scenes, losses)


@pytest.fixture(scope="module")
def trained() -> Trained:
    return overfit("fp32")


@pytest.fixture(scope="module")
def trained_bf16() -> Trained:
    return overfit("bf16")


@pytest.fixture(params=["fp32", "bf16"])
def trained_either(request: pytest.FixtureRequest) -> Trained:
    """The overfit model trained in float32 and with bfloat16 autocast."""
    return request.getfixturevalue("trained" if request.param == "fp32" else "trained_bf16")


# --- shapes ----------------------------------------------------------------------------------


@pytest.mark.parametrize("variant", ["softmax", "relook"])
def test_train_forward_returns_scalar_losses(variant: str) -> None:
    scenes = two_scenes()
    model = build_model(tiny_config(variant), seed=0).train()
    losses = model([s.image() for s in scenes], [s.target() for s in scenes])
    expected = {"loss_objectness", "loss_rpn_box_reg", "loss_classifier", "loss_box_reg", "loss_mask"}
    if variant == "relook":
        expected.add("loss_mask_relook")
    assert set(losses) == expected
    for value in losses.values():
        assert value.shape == () and torch.isfinite(value)
    sum(losses.values()).backward()  # type: ignore[union-attr]
    assert model.roi_heads.mask_logits.weight.grad is not None


def test_train_on_an_image_without_objects_and_fused_only_loss() -> None:
    scene = two_scenes()[0]
    empty = target_from_masks(np.zeros(0, np.int64), np.zeros((0, H, W), bool), np.zeros((0, H, W), bool))
    model = build_model(tiny_config(relook_stage1_loss=False), seed=0).train()
    losses = model([scene.image(), scene.image()], [scene.target(), empty])
    assert "loss_mask" not in losses and "loss_mask_relook" in losses
    background_only = build_model(tiny_config(), seed=0).train()([scene.image()], [empty])
    assert all(torch.isfinite(v) for v in background_only.values())
    assert float(background_only["loss_mask"].detach()) == 0.0


def test_eval_forward_shapes_at_the_callers_size() -> None:
    rng = np.random.default_rng(1)
    scene = make_scene(rng, h=80, w=120)  # resized to 64x96 inside, masks come back at 80x120
    model = build_model(tiny_config(max_size=96), seed=0).eval()
    with torch.no_grad():
        (out,) = model([scene.image()])
    n = len(out["scores"])
    assert n > 0  # an untrained model's class scores (~1/4) pass the 0.05 threshold
    assert out["boxes"].shape == (n, 4) and out["boxes"].dtype == torch.float32
    assert out["labels"].dtype == torch.int64 and set(out["labels"].tolist()) <= {1, 2, 3}
    assert out["visible_masks"].shape == out["occluded_masks"].shape == (n, 80, 120)
    assert out["visible_masks"].dtype == out["occluded_masks"].dtype == torch.bool
    assert not (out["visible_masks"] & out["occluded_masks"]).any()
    assert float(out["boxes"][:, 2].max()) <= 120 and float(out["boxes"][:, 3].max()) <= 80
    assert n <= 100 and bool((out["scores"][:-1] >= out["scores"][1:]).all())


# --- the density map and mask helpers --------------------------------------------------------


def test_density_map_equals_hand_computation() -> None:
    def const(p: list[float]) -> torch.Tensor:
        return torch.tensor(p)[:, None, None].expand(3, 2, 2)

    p_d = torch.arange(12, dtype=torch.float32).reshape(3, 2, 2) / 12
    p_c = torch.rand(3, 2, 2, generator=torch.Generator().manual_seed(0))
    probs = torch.stack([const([0.2, 0.5, 0.3]), const([0.6, 0.1, 0.3]), p_c, p_d])
    boxes = torch.tensor([
        [0.0, 0.0, 32.0, 32.0],  # A: cells x 0-1, y 0-1
        [16.0, 16.0, 64.0, 48.0],  # B: x floor(1)..ceil(4) -> 1-3, y 1-2
        [32.0, 32.0, 64.0, 64.0],  # C (image 1): cells 2-3 x 2-3, its 2x2 probs unchanged
        [8.0, 40.0, 12.0, 44.0],  # D: one cell (y 2, x 0): bilinear 2x2 -> 1x1 is the mean
    ])
    density = instance_density_map(probs, boxes, torch.tensor([0, 0, 1, 0]), (2, 4, 4), 1 / 16)
    expected = torch.zeros(2, 3, 4, 4)
    expected[0, :, 0:2, 0:2] += torch.tensor([0.2, 0.5, 0.3])[:, None, None]
    expected[0, :, 1:3, 1:4] += torch.tensor([0.6, 0.1, 0.3])[:, None, None]
    expected[0, :, 2, 0] += p_d.mean(dim=(1, 2))
    expected[1, :, 2:4, 2:4] = p_c
    torch.testing.assert_close(density, expected)
    assert float(density[0, 0, 1, 1]) == pytest.approx(0.8)  # A and B overlap: summed, unnormalised


def test_mask_targets_one_hot_resize_argmax() -> None:
    labels = torch.zeros(1, 8, 8, dtype=torch.uint8)
    labels[0, :, :4] = 1
    labels[0, :, 4:] = 2
    out = mask_targets(labels, torch.tensor([[0.0, 0.0, 8.0, 8.0]]), torch.tensor([0]), 4)
    assert out.dtype == torch.int64
    assert out[0].tolist() == [[1, 1, 2, 2]] * 4


def test_paste_mask_labels() -> None:
    logits = torch.zeros(1, 3, 2, 2)
    for (y, x), label in {(0, 0): 1, (0, 1): 2, (1, 0): 0, (1, 1): 1}.items():
        logits[0, label, y, x] = 10.0
    out = paste_mask_labels(logits, torch.tensor([[2.0, 2.0, 6.0, 6.0]]), (8, 8))
    expected = np.zeros((8, 8), np.uint8)
    expected[2:4, 2:4], expected[2:4, 4:6], expected[4:6, 4:6] = 1, 2, 1
    assert np.array_equal(out[0].numpy(), expected)


def test_paste_mask_labels_occluded_bias_moves_only_close_pixels_to_occluded() -> None:
    # one row of 4 pixels: bg wins by 0.3, visible wins by 0.8, bg wins by 2, occluded already wins
    logits = torch.tensor([[0.3, 0.0, 0.0], [0.0, 0.8, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 1.0]]).T
    logits = logits.reshape(1, 3, 1, 4)
    box = torch.tensor([[0.0, 0.0, 4.0, 1.0]])
    labels = {bias: paste_mask_labels(logits, box, (1, 4), occluded_bias=bias)[0, 0].tolist()
              for bias in (0.0, 0.5, 1.0, 2.5)}
    assert labels[0.0] == [0, 1, 0, 2]
    assert labels[0.5] == [2, 1, 0, 2]  # only the background pixel 0.3 behind flips
    assert labels[1.0] == [2, 2, 0, 2]
    assert labels[2.5] == [2, 2, 2, 2]
    assert paste_mask_labels(logits, box, (1, 4), occluded_bias=-2.0)[0, 0].tolist() == [0, 1, 0, 0]
    assert logits[0, 2].tolist() == [[0.0, 0.0, 0.0, 1.0]]  # the caller's logits are left as they were


def test_occluded_logit_bias_grows_occluded_masks_and_leaves_detections_alone() -> None:
    from pilepick.segment.factory import set_occluded_bias

    model = build_model(tiny_config("relook"), seed=0).eval()
    image = image_to_tensor(make_scene(np.random.default_rng(4)).rgb)
    outputs = {}
    for bias in (0.0, 3.0):
        set_occluded_bias(model, bias)
        assert model.config.occluded_logit_bias == bias
        with torch.no_grad():
            (outputs[bias],) = model([image])
    plain, biased = outputs[0.0], outputs[3.0]
    assert len(plain["scores"]) > 0
    for key in ("boxes", "scores", "labels"):
        assert torch.equal(plain[key], biased[key])
    assert int(biased["occluded_masks"].sum()) > int(plain["occluded_masks"].sum())
    assert not (biased["visible_masks"] & ~plain["visible_masks"]).any()  # visible only shrinks
    for bad in (float("nan"), float("inf"), "1", True):
        with pytest.raises(InvalidArgumentError, match="occluded_logit_bias"):
            set_occluded_bias(model, bad)
    with pytest.raises(InvalidArgumentError, match="maskrcnn"):
        tiny_config("maskrcnn").replace(occluded_logit_bias=1.0)


# --- structure -------------------------------------------------------------------------------


def test_relook_shares_res5_and_deconv_with_stage1() -> None:
    relook = build_model(tiny_config("relook"), seed=0)
    softmax = build_model(tiny_config("softmax"), seed=0)
    heads = relook.roi_heads
    assert heads.relook_conv is not None and heads.relook_logits is not None
    extra = count_parameters(heads.relook_conv) + count_parameters(heads.relook_logits)
    assert count_parameters(relook) == count_parameters(softmax) + extra
    calls = {"res5": 0, "deconv": 0}
    heads.res5.register_forward_hook(lambda *_: calls.__setitem__("res5", calls["res5"] + 1))
    upsample = heads.upsample  # mask_deconv's parameters, as a 1x1 conv and a pixel shuffle

    def counted(x: torch.Tensor) -> torch.Tensor:
        calls["deconv"] += 1
        return upsample(x)

    heads.upsample = counted  # type: ignore[method-assign]
    scene = two_scenes()[0]
    with torch.no_grad():
        relook.eval()([scene.image()])
    # res5: box head, stage 1, stage 2; deconv: stage 1, stage 2 -- the same modules
    assert calls == {"res5": 3, "deconv": 2}


def test_upsample_is_the_mask_deconvolution() -> None:
    heads = build_model(tiny_config("relook"), seed=0).roi_heads
    x = torch.randn(5, heads.mask_deconv.in_channels, 7, 7, dtype=torch.float64, requires_grad=True)
    heads = heads.double()
    expected, got = heads.mask_deconv(x), heads.upsample(x)
    assert got.shape == (5, heads.mask_deconv.out_channels, 14, 14)
    torch.testing.assert_close(got, expected, rtol=0, atol=1e-12)
    grad = torch.randn_like(expected)
    params = [x, heads.mask_deconv.weight, heads.mask_deconv.bias]
    for a, b in zip(torch.autograd.grad((expected * grad).sum(), params),
                    torch.autograd.grad((got * grad).sum(), params)):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-10)


def test_stage1_logits_are_the_labels_channels_of_the_class_specific_convolution() -> None:
    heads = build_model(tiny_config("relook"), seed=0).roi_heads.double()
    torch.nn.init.normal_(heads.mask_logits.weight)
    torch.nn.init.normal_(heads.mask_logits.bias)
    x = torch.randn(6, heads.mask_deconv.in_channels, 7, 7, dtype=torch.float64)
    labels = torch.tensor([3, 1, 2, 3, 3, 1])
    full = heads.mask_logits(torch.relu(heads.mask_deconv(x)))            # (6, 3 K, 14, 14)
    expected = full.view(6, heads.num_classes, 3, 14, 14)[torch.arange(6), labels - 1]
    got = heads.stage1_logits(x, labels)
    torch.testing.assert_close(got, expected, rtol=0, atol=1e-12)
    grad = torch.randn_like(expected)
    params = [heads.mask_logits.weight, heads.mask_logits.bias, heads.mask_deconv.weight]
    for a, b in zip(torch.autograd.grad((expected * grad).sum(), params),
                    torch.autograd.grad((got * grad).sum(), params)):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-10)


def test_narrow_resnet_matches_torchvision_layout() -> None:
    norm = norm_layer_factory("group")
    ours = _narrow_resnet("resnet18", 64, norm).state_dict()
    ref = {k: v for k, v in torchvision.models.resnet18(weights=None, norm_layer=norm).state_dict().items()
           if not k.startswith("fc.")}
    assert {k: v.shape for k, v in ours.items()} == {k: v.shape for k, v in ref.items()}
    parts = build_resnet_parts("resnet50", 8, "batch")
    assert parts.trunk(torch.zeros(1, 3, 64, 96)).shape == (1, parts.c4_channels, 4, 6)
    assert parts.res5(torch.zeros(2, parts.c4_channels, 7, 7)).shape == (2, parts.res5_channels, 7, 7)


def test_softmax_x2_doubles_the_mask_loss_only() -> None:
    scenes = two_scenes()
    images, targets = [s.image() for s in scenes], [s.target() for s in scenes]
    losses = {}
    for variant in ("softmax", "softmax_x2"):
        model = build_model(tiny_config(variant), seed=0).train()
        torch.manual_seed(1)
        losses[variant] = {k: float(v.detach()) for k, v in model(images, targets).items()}
    one, two = losses["softmax"], losses["softmax_x2"]
    assert two["loss_mask"] == pytest.approx(2 * one["loss_mask"], rel=1e-5)
    assert {k: v for k, v in two.items() if k != "loss_mask"} == pytest.approx(
        {k: v for k, v in one.items() if k != "loss_mask"}, rel=1e-5)


def test_deterministic_given_a_seed() -> None:
    scenes = two_scenes()
    images, targets = [s.image() for s in scenes], [s.target() for s in scenes]

    def run(seed: int) -> tuple[list[float], torch.Tensor]:
        model = build_model(tiny_config(), seed=seed)
        optimizer = torch.optim.SGD(model.parameters(), lr=0.01, momentum=0.9)
        torch.manual_seed(seed)
        losses = [train_step(model, optimizer, images, targets)["loss"] for _ in range(3)]
        return losses, model.roi_heads.mask_logits.weight.detach().clone()

    first, second, other = run(0), run(0), run(1)
    assert first[0] == second[0] and torch.equal(first[1], second[1])
    assert first[0] != other[0]


# --- training --------------------------------------------------------------------------------


def test_overfit_loss_decreases(trained_either: Trained) -> None:
    losses = np.array(trained_either.losses)
    assert np.isfinite(losses).all()
    assert losses[-10:].mean() < 0.5 * losses[:10].mean()


def test_overfit_two_images_reaches_mpq(trained_either: Trained) -> None:
    trained = trained_either
    for p in trained.model.parameters():
        assert p.dtype == torch.float32  # bf16 autocast leaves the weights in float32
    with torch.no_grad():
        outs = trained.model([s.image() for s in trained.scenes])
    result = evaluate([(s.gt(), predictions(o)) for s, o in zip(trained.scenes, outs)]).overall
    assert result.num_classes == 3
    assert result.mpq > 0.5, result.table()


def test_bf16_inference_of_the_fp32_model_scores_as_fp32(trained: Trained) -> None:
    images = [s.image() for s in trained.scenes]
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        outs = trained.model(images)
    for out in outs:  # boxes, scores and masks come back in float32 / bool, not bfloat16
        assert out["boxes"].dtype == out["scores"].dtype == torch.float32
        assert out["visible_masks"].dtype == torch.bool
    result = evaluate([(s.gt(), predictions(o)) for s, o in zip(trained.scenes, outs)]).overall
    assert result.mpq > 0.5, result.table()
    scene = trained.scenes[0]
    fp32 = predict_image(trained.model, scene.rgb, score_threshold=0.5)
    bf16 = predict_image(trained.model, scene.rgb, score_threshold=0.5, precision="bf16")
    assert bf16.scores.dtype == np.float64 and bf16.visible.dtype == np.bool_
    # The same objects; a weak duplicate near the threshold may differ (emulated bf16 on a CPU
    # without AVX-512 bf16 rounds differently from AMX).
    assert set(bf16.class_ids.tolist()) == set(fp32.class_ids.tolist())
    with pytest.raises(InvalidArgumentError, match="fp16"):
        predict_image(trained.model, scene.rgb, precision="fp16")


def test_predict_perceived(trained: Trained) -> None:
    scene = trained.scenes[0]
    perceived = predict_perceived(trained.model, scene.rgb, score_threshold=0.5)
    assert isinstance(perceived, Perceived)
    assert len(perceived.instances) >= len(scene.class_ids)
    assert perceived.status.num_instances == len(perceived.instances)
    inst = perceived.instances[0]
    assert inst.visible.shape == (H, W) and inst.visible.dtype == np.bool_
    assert {i.class_id for i in perceived.instances} <= {1, 2, 3}
    assert trained.model.training is False
    empty = predict_perceived(trained.model, scene.rgb, score_threshold=1.01)
    assert empty.instances == () and empty.status.num_instances == 0
    with pytest.raises(InvalidArgumentError, match="uint8"):
        predict_perceived(trained.model, scene.rgb.astype(np.float32))


# --- weights ---------------------------------------------------------------------------------


def test_save_load_round_trip(trained: Trained, tmp_path) -> None:
    path = tmp_path / "weights" / "relook.pt"
    save_weights(path, trained.model, trained.model.config, {"steps": 150, "note": "toy"})
    assert os.listdir(path.parent) == ["relook.pt"]  # no temporary file left behind
    model, config, metadata = load_weights(path)
    assert config == trained.model.config and metadata == {"steps": 150, "note": "toy"}
    assert not model.training
    images = [s.image() for s in trained.scenes]
    with torch.no_grad():
        before, after = trained.model(images), model(images)
    for a, b in zip(before, after):
        assert a.keys() == b.keys()
        for key in a:
            assert torch.equal(a[key], b[key]), key


def test_missing_and_corrupt_weight_files(tmp_path) -> None:
    with pytest.raises(AssetFileError, match="pilepick train"):
        load_weights(tmp_path / "none.pt")
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a torch file")
    with pytest.raises(CorruptFileError, match="garbage.pt"):
        load_weights(garbage)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(2)}, other)
    with pytest.raises(CorruptFileError, match="other.pt"):
        load_weights(other)
    model = build_model(tiny_config("softmax"), seed=0)
    mismatched = tmp_path / "mismatched.pt"
    save_weights(mismatched, model)
    payload = torch.load(mismatched, weights_only=True)
    payload["config"]["num_classes"] = 5
    torch.save(payload, mismatched)
    with pytest.raises(CorruptFileError, match="does not fit"):
        load_weights(mismatched)
    with pytest.raises(InvalidArgumentError, match="JSON"):
        save_weights(tmp_path / "x.pt", model, metadata={"bad": object()})


# --- inputs and configs ----------------------------------------------------------------------


def test_invalid_targets_and_images() -> None:
    scene = two_scenes()[0]
    model = build_model(tiny_config("softmax"), seed=0).train()
    target = scene.target()
    with pytest.raises(InvalidArgumentError, match="targets are required"):
        model([scene.image()])
    bad = dict(target, occluded_masks=target["visible_masks"].clone())
    with pytest.raises(InvalidArgumentError, match="both visible and occluded"):
        model([scene.image()], [bad])
    with pytest.raises(InvalidArgumentError, match="1..3"):
        model([scene.image()], [dict(target, labels=torch.zeros_like(target["labels"]))])
    with pytest.raises(InvalidArgumentError, match="lacks"):
        model([scene.image()], [{"boxes": target["boxes"]}])
    with pytest.raises(InvalidArgumentError, match="float"):
        model([torch.zeros(3, H, W, dtype=torch.uint8)], [target])


def test_target_from_masks_uses_amodal_boxes() -> None:
    vis = np.zeros((2, 10, 12), bool)
    occ = np.zeros((2, 10, 12), bool)
    vis[0, 2:5, 3:7] = True
    occ[0, 5:8, 3:9] = True  # amodal rows 2-7, cols 3-8
    target = target_from_masks([2, 1], vis, occ)  # instance 1 is empty: dropped
    assert target["boxes"].tolist() == [[3.0, 2.0, 9.0, 8.0]]
    assert target["labels"].tolist() == [2]
    assert target["visible_masks"].dtype == torch.uint8
    record = ImageRecord("a.png", 12, 10, [InstanceRecord.from_amodal(2, vis[0] | occ[0], vis[0]),
                                           InstanceRecord.from_amodal(1, vis[1] | occ[1], vis[1])])
    from_record = record_to_target(record)  # the empty instance is dropped there too
    assert from_record["boxes"].tolist() == target["boxes"].tolist()
    assert torch.equal(from_record["occluded_masks"], target["occluded_masks"])


def test_config_presets_and_round_trip() -> None:
    paper = SegmenterConfig.paper(40)
    assert paper.backbone == "resnet50" and (paper.min_size, paper.max_size) == (600, 1000)
    assert paper.anchor_sizes == (64, 128, 256, 512) and paper.rois_per_image == 512
    assert (paper.rpn_pre_nms_train, paper.rpn_post_nms_train) == (12000, 2000)
    assert (paper.rpn_pre_nms_test, paper.rpn_post_nms_test) == (6000, 1000)
    assert (paper.nms_thresh, paper.score_thresh, paper.detections_per_img) == (0.3, 0.05, 100)
    cpu = SegmenterConfig.cpu(10)
    assert (cpu.backbone, cpu.norm, cpu.rois_per_image, cpu.base_width) == ("resnet18", "group", 64, 32)
    assert paper.base_width == 64
    assert cpu.anchor_sizes == (16, 32, 64, 128) and cpu.rpn_pre_nms_train < paper.rpn_pre_nms_train
    assert SegmenterConfig.from_dict(paper.to_dict()) == paper
    assert SegmenterConfig.cpu(3, "softmax_x2").mask_loss_weight == 2.0
    with pytest.raises(InvalidArgumentError, match="variant"):
        SegmenterConfig(3, variant="sigmoid")
    with pytest.raises(InvalidArgumentError, match="unknown config keys"):
        SegmenterConfig.from_dict({"num_classes": 3, "depth": 50})
    with pytest.raises(InvalidArgumentError, match="nms_thresh"):
        SegmenterConfig(3, nms_thresh=1.5)


# --- finding a class -------------------------------------------------------------------------


def test_add_found_appends_the_best_roi_of_each_missing_class() -> None:
    heads = build_model(tiny_config(), seed=0).roi_heads
    proposals = [torch.tensor([[0.0, 0.0, 10.0, 10.0], [5.0, 5.0, 20.0, 20.0], [30.0, 30.0, 40.0, 50.0]]),
                 torch.zeros((0, 4))]
    class_logits = torch.tensor([[2.0, 1.0, 0.0, 0.0],    # background, classes 1, 2, 3
                                 [1.0, 0.0, 3.0, 0.0],    # the best RoI for class 2
                                 [1.0, 0.0, 1.0, 0.5]])   # the best for class 3
    deltas = torch.zeros((3, 16))  # zero deltas decode to the proposal itself
    detections = ([torch.tensor([[1.0, 1.0, 9.0, 9.0]]), torch.zeros((0, 4))],
                  [torch.tensor([0.9])], [torch.tensor([1])])
    detections[1].append(torch.zeros(0))
    detections[2].append(torch.zeros(0, dtype=torch.int64))
    boxes, scores, labels = heads.add_found(class_logits, deltas, proposals, [(64, 64), (64, 64)],
                                            [[1, 2, 2, 3], [2]], detections)
    assert labels[0].tolist() == [1, 2, 3]  # class 1 was detected: kept, nothing added; 2 once
    probs = torch.softmax(class_logits, -1)
    torch.testing.assert_close(scores[0], torch.stack([torch.tensor(0.9), probs[1, 2], probs[2, 3]]))
    torch.testing.assert_close(boxes[0], torch.tensor([[1.0, 1.0, 9.0, 9.0], [5.0, 5.0, 20.0, 20.0],
                                                       [30.0, 30.0, 40.0, 50.0]]))
    assert len(boxes[1]) == len(scores[1]) == len(labels[1]) == 0  # no proposals: nothing to find


def call_counting_rois(model: OcclusionMaskRCNN, module: torch.nn.Module, image: torch.Tensor,
                       floors: torch.Tensor) -> tuple[dict[str, torch.Tensor], list[int]]:
    """``model([image], min_scores=[floors])``'s detections, and the RoI count of each call of
    ``module`` in it."""
    rois: list[int] = []
    hook = module.register_forward_hook(lambda mod, args, out: rois.append(args[0].shape[0]))
    try:
        with torch.no_grad():
            (part,) = model([image], min_scores=[floors])
    finally:
        hook.remove()
    return part, rois


def test_min_scores_return_the_full_calls_detections_above_them_and_skip_the_others_relook(
        trained: Trained) -> None:
    model, image = trained.model, trained.scenes[0].image()
    with torch.no_grad():
        (full,) = model([image])
    scores, labels = full["scores"], full["labels"]
    assert len(scores) >= 3, "the overfit model should detect the scene's objects"
    floors = torch.full((4,), float(scores.median()))
    floors[int(labels[scores.argmin()])] = 2.0  # a class of its own: none of its detections come back
    expected = scores >= floors[labels]
    assert 0 < int(expected.sum()) < len(scores)
    part, relook_rois = call_counting_rois(model, model.roi_heads.relook_logits, image, floors)
    assert relook_rois == [int(expected.sum())]  # the relook pass ran on the returned ones only
    for key in ("boxes", "scores", "labels", "visible_masks", "occluded_masks"):
        torch.testing.assert_close(part[key], full[key][expected], rtol=0, atol=0)
    # A find class comes back through its most confident detection, whatever the floor.
    c = int(labels[0])
    with torch.no_grad():
        (found,) = model([image], min_scores=[torch.full((4,), 2.0)], find=[[c]])
    mine = torch.where(labels == c)[0]
    best = mine[scores[mine].argmax()]
    assert found["labels"].tolist() == [c] and float(found["scores"][0]) == float(scores[best])
    torch.testing.assert_close(found["visible_masks"][0], full["visible_masks"][best], rtol=0, atol=0)
    with pytest.raises(InvalidArgumentError, match="one \\(4,\\) tensor per image"):
        model([image], min_scores=[floors, floors])
    with pytest.raises(InvalidArgumentError, match=r"min_scores\[0\] must be a \(4,\) float tensor.*\(3,\)"):
        model([image], min_scores=[torch.zeros(3)])


def test_min_scores_without_relook_compute_only_the_returned_masks(trained: Trained) -> None:
    """A softmax model (the relook model's weights without its stage 2) computes stage 1 for the
    returned detections only: no density map needs the others."""
    model = build_model(tiny_config("softmax"), seed=0)
    missing, unexpected = model.load_state_dict(trained.model.state_dict(), strict=False)
    assert not missing and unexpected and all("relook" in key for key in unexpected)
    model.eval()
    image = trained.scenes[0].image()
    with torch.no_grad():
        (full,) = model([image])
    scores = full["scores"]
    floors = torch.full((4,), float(scores.median()))
    expected = scores >= floors[full["labels"]]
    assert 0 < int(expected.sum()) < len(scores)
    part, stage1_rois = call_counting_rois(model, model.roi_heads.mask_logits, image, floors)
    assert stage1_rois == [int(expected.sum())]
    for key in ("boxes", "scores", "labels", "visible_masks", "occluded_masks"):
        torch.testing.assert_close(part[key], full[key][expected], rtol=0, atol=0)


def test_find_gives_a_weak_class_its_best_detection(trained: Trained) -> None:
    blank = np.full((H, W, 3), 90, np.uint8)  # the background colour: nothing to detect
    # A threshold above every detection on it (the tiny model may still see something there).
    strict = max(0.5, float(predict_image(trained.model, blank, score_threshold=0.0).scores.max(initial=0.0)) + 1e-3)
    assert len(predict_image(trained.model, blank, score_threshold=strict).class_ids) == 0
    found = predict_image(trained.model, blank, score_threshold=strict, find=(2,))
    assert found.class_ids.tolist() == [2] and 0.0 < found.scores[0] < strict
    assert found.visible.shape == (1, H, W)
    scene = trained.scenes[0]
    plain = predict_image(trained.model, scene.rgb, score_threshold=0.5)
    detected = sorted(set(plain.class_ids.tolist()))
    again = predict_image(trained.model, scene.rgb, score_threshold=0.5, find=detected)
    assert again.class_ids.tolist() == plain.class_ids.tolist()  # found already: nothing changes
    np.testing.assert_array_equal(again.visible, plain.visible)
    weak = sorted({1, 2, 3} - set(detected))
    if weak:  # a class under the threshold: its one most confident detection joins
        every = predict_image(trained.model, scene.rgb, score_threshold=0.0)
        more = predict_image(trained.model, scene.rgb, score_threshold=0.5, find=weak)
        assert sorted(more.class_ids.tolist()) == sorted(plain.class_ids.tolist() + weak)
        if (every.class_ids == weak[0]).any():
            best = max(every.scores[every.class_ids == weak[0]])
            assert more.scores[more.class_ids == weak[0]].tolist() == [best]
    with pytest.raises(InvalidArgumentError, match=r"\[7\]"):
        predict_image(trained.model, scene.rgb, find=(7,))
    with pytest.raises(InvalidArgumentError, match="one sequence of class ids per image"):
        trained.model([scene.image()], find=[[1], [2]])
