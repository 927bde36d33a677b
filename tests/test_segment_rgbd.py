"""Tests for the RGB-D input of the segmenter (``SegmenterConfig.input == "rgbd"``, ``pilepick train --input``)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import torch
from segment_helpers import H, W, Scene, make_scene, tiny_config, two_scenes, write_dataset, write_splits

from pilepick.cli import main
from pilepick.core.io import write_depth
from pilepick.data.annotations import read_annotations, write_annotations
from pilepick.data.dataset import PileDataset, hflip, rgbd_to_tensor
from pilepick.core.errors import AssetFileError, InvalidArgumentError
from pilepick.perception.learned import LearnedPerception
from pilepick.segment.config import DEPTH_MEAN_M, DEPTH_STD_M, SegmenterConfig
from pilepick.segment.evaluation import predict_dataset
from pilepick.segment.factory import build_segmenter
from pilepick.segment.model import ImagePrediction, build_model, predict_image
from pilepick.segment.init_weights import load_init
from pilepick.segment.sources import DatasetSource
from pilepick.segment.trainer import TrainConfig, train
from pilepick.segment.step import SGDConfig, train_step
from pilepick.segment.weights import load_weights, save_weights

torch.set_num_threads(1)


def scene_depth(scene: Scene) -> np.ndarray:
    """(H, W) float32 metres: the floor at 1.0 m, object ``i`` at 0.95 - 0.05 i where it is visible."""
    depth = np.full(scene.rgb.shape[:2], 1.0, np.float32)
    for i, visible in enumerate(scene.visible):
        depth[visible] = 0.95 - 0.05 * i
    return depth


def write_rgbd_dataset(folder: Path, scenes: list[Scene]) -> None:
    """``write_dataset`` plus a depth PNG per image (as ``pilepick dataset sim`` writes them)."""
    write_dataset(folder, scenes)
    annotations = read_annotations(folder / "annotations.json")
    for k, (record, scene) in enumerate(zip(annotations.images, scenes)):
        record.depth_file = f"depth/{k:03d}.png"
        write_depth(folder / record.depth_file, scene_depth(scene))
    write_annotations(folder / "annotations.json", annotations)


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Train (4 images) and val (2 images) splits with depth."""
    return write_splits(tmp_path_factory.mktemp("rgbd"), seed=3, train=4, val=2, writer=write_rgbd_dataset)


@pytest.fixture(scope="module")
def no_depth(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same kind of data, without depth images (as ``--no-depth`` or 2D synthesis writes it)."""
    root = tmp_path_factory.mktemp("rgb_only")
    rng = np.random.default_rng(3)
    write_dataset(root / "train", [make_scene(rng) for _ in range(2)])
    return root


def described(pred: ImagePrediction) -> list[tuple[int, float, bytes, bytes]]:
    return [(int(c), float(s), np.packbits(v).tobytes(), np.packbits(o).tobytes())
            for c, s, v, o in zip(pred.class_ids, pred.scores, pred.visible, pred.occluded)]


def quick(iters: int = 2, **changes: object) -> TrainConfig:
    values: dict[str, object] = dict(iters=iters, batch_size=2, seed=0, sgd=SGDConfig(lr=0.01, warmup_iters=2),
                                     val_every=0, checkpoint_every=1, log_every=1, precision="fp32")
    values.update(changes)
    return TrainConfig(**values)  # type: ignore[arg-type]


# --- config ----------------------------------------------------------------------------------


def test_config_input_is_validated_and_sets_the_channels() -> None:
    rgb, rgbd = tiny_config(), tiny_config(input="rgbd")
    assert rgb.input == "rgb" and rgb.input_channels == 3 and rgb.channel_mean == rgb.image_mean
    assert rgbd.input_channels == 4 and rgbd.channel_mean == rgb.image_mean + (DEPTH_MEAN_M,)
    assert rgbd.channel_std == rgb.image_std + (DEPTH_STD_M,)
    assert 0.5 < DEPTH_MEAN_M < 1.0 and 0.0 < DEPTH_STD_M < 0.5  # the top camera is 1.0 m above the floor
    with pytest.raises(InvalidArgumentError, match="input must be one of .*'depth'"):
        tiny_config(input="depth")
    for bad in (0.0, -1.0, float("nan"), True):
        with pytest.raises(InvalidArgumentError, match="depth_std"):
            tiny_config(input="rgbd", depth_std=bad)
    assert SegmenterConfig.from_dict(rgbd.to_dict()) == rgbd
    old = {k: v for k, v in rgbd.to_dict().items() if k not in ("input", "depth_mean", "depth_std")}
    assert SegmenterConfig.from_dict(old) == rgb  # a config saved before the field: RGB


def test_conv1_takes_the_input_channels_and_images_are_checked() -> None:
    for variant in ("relook", "maskrcnn"):
        model = build_segmenter(tiny_config(variant, input="rgbd"), seed=0).eval()
        convs = [m for m in model.modules() if isinstance(m, torch.nn.Conv2d)]
        assert convs[0].in_channels == 4 and sum(c.in_channels == 4 for c in convs) == 1
        scene = two_scenes()[0]
        with pytest.raises(InvalidArgumentError, match=r"\(4, H, W\).*'rgbd', got \(3, 64, 64\)"):
            model([scene.image()])
        (det,) = model([rgbd_to_tensor(scene.rgb, scene_depth(scene))])
        assert det["visible_masks"].shape[1:] == (H, W)
    with pytest.raises(InvalidArgumentError, match=r"\(3, H, W\).*'rgb', got \(4, 64, 64\)"):
        build_model(tiny_config(), seed=0)([torch.zeros(4, H, W)])


# --- training --------------------------------------------------------------------------------


def test_a_tiny_rgbd_model_learns_and_trains_its_depth_weights() -> None:
    scenes = two_scenes()
    images = [rgbd_to_tensor(s.rgb, scene_depth(s)) for s in scenes]
    targets = [s.target() for s in scenes]
    torch.manual_seed(0)
    model = build_model(tiny_config(input="rgbd"), seed=0)
    depth_weights = model.backbone[0].weight[:, 3].detach().clone()
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-2)
    losses = np.array([train_step(model, optimizer, images, targets, lr=1e-2 * min(1.0, (it + 1) / 10))["loss"]
                       for it in range(60)])
    assert np.isfinite(losses).all()
    assert losses[-10:].mean() < 0.5 * losses[:10].mean()
    assert not torch.equal(model.backbone[0].weight[:, 3], depth_weights)


def test_the_stock_peer_trains_on_rgbd_too() -> None:
    scenes = two_scenes()
    model = build_segmenter(tiny_config("maskrcnn", input="rgbd"), seed=0).train()
    losses = model([rgbd_to_tensor(s.rgb, scene_depth(s)) for s in scenes], [s.target() for s in scenes])
    total = sum(losses.values())
    assert torch.isfinite(total)
    total.backward()
    assert float(model.net.backbone[0].weight.grad[:, 3].abs().sum()) > 0


def test_rgbd_run_trains_validates_and_evaluates_with_depth(data: Path, tmp_path: Path) -> None:
    config = tiny_config(input="rgbd")
    source = DatasetSource(PileDataset(data, split="train", with_depth=True), 0)
    result = train(tmp_path / "run", config, quick(2, val_every=2), source,
                   PileDataset(data, split="val", with_depth=True), progress=False)
    model, saved, _ = load_weights(result.best_path)
    assert saved.input == "rgbd" and model.backbone[0].in_channels == 4
    # predict_dataset reads the depth for an rgbd model, whatever the dataset was opened with.
    plain = predict_dataset(model, PileDataset(data, split="val"))
    assert len(plain) == 2
    deep = predict_dataset(model, PileDataset(data, split="val", with_depth=True))
    assert [[p.score for p in i.pred] for i in plain] == [[p.score for p in i.pred] for i in deep]
    with pytest.raises(InvalidArgumentError, match="3-channel images, but the model's input 'rgbd' takes 4"):
        train(tmp_path / "rgb_data", config, quick(1), DatasetSource(PileDataset(data, split="train"), 0),
              progress=False)
    assert not (tmp_path / "rgb_data").exists()


# --- --init from RGB weights ------------------------------------------------------------------


def test_init_from_rgb_weights_starts_with_the_rgb_models_function(tmp_path: Path) -> None:
    rgb_config = tiny_config()
    rgb = build_model(rgb_config, seed=0)
    path = save_weights(tmp_path / "rgb.pt", rgb)
    rgbd = build_model(rgb_config.replace(input="rgbd"), seed=7)
    record = load_init(rgbd, rgbd.config, path)
    assert record["zero_depth_column"] == "backbone.0.weight" and record["reinitialised"] == []
    state, own = rgb.state_dict(), rgbd.state_dict()
    assert all(torch.equal(own[k], state[k]) for k in state if k != "backbone.0.weight")
    assert torch.equal(own["backbone.0.weight"][:, :3], state["backbone.0.weight"])
    assert not own["backbone.0.weight"][:, 3].any()
    rng = np.random.default_rng(0)
    for scene in two_scenes():
        expected = described(predict_image(rgb, scene.rgb))
        assert len(expected) >= 2, "the untrained tiny model should detect a few things"
        for depth in (scene_depth(scene), rng.uniform(0.3, 2.0, (H, W)).astype(np.float32),
                      np.zeros((H, W), np.float32)):
            assert described(predict_image(rgbd, scene.rgb, depth)) == expected


def test_other_init_mismatches_keep_their_errors(tmp_path: Path) -> None:
    rgbd_path = save_weights(tmp_path / "rgbd.pt", build_model(tiny_config(input="rgbd"), seed=0))
    rgb = build_model(tiny_config(), seed=0)
    with pytest.raises(InvalidArgumentError, match=r"differ from the model to train in \['input'\]"):
        load_init(rgb, rgb.config, rgbd_path)  # RGB-D weights cannot start an RGB model
    rgb_path = save_weights(tmp_path / "rgb.pt", rgb)
    other = build_model(tiny_config(input="rgbd", rpn_hidden_channels=16), seed=0)
    with pytest.raises(InvalidArgumentError, match=r"\['input', 'rpn_hidden_channels'\]"):
        load_init(other, other.config, rgb_path)
    wider = build_model(tiny_config(input="rgbd", base_width=16), seed=0)  # both at once: depth column, then widths
    record = load_init(wider, wider.config, rgb_path)
    assert record["zero_depth_column"] == "backbone.0.weight" and record["widened_from"] == {"base_width": 8}
    conv1 = wider.state_dict()["backbone.0.weight"]
    assert torch.equal(conv1[0::2, :3], rgb.state_dict()["backbone.0.weight"]) and not conv1[:, 3].any()


def test_train_command_input_rgbd_with_init_from_rgb(data: Path, no_depth: Path, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    common = ["--iters", "1", "--val-every", "1", "--base-width", "8", "--rois-per-image", "16", "--no-progress",
              "--precision", "fp32"]
    assert main(["train", "--data", str(data), "--out", str(tmp_path / "rgb"), *common]) == 0
    assert load_weights(tmp_path / "rgb" / "best.pt")[1].input == "rgb"
    assert main(["train", "--data", str(data), "--out", str(tmp_path / "rgbd"), "--input", "rgbd",
                 "--init", str(tmp_path / "rgb" / "best.pt"), *common]) == 0
    record = json.loads((tmp_path / "rgbd" / "train.json").read_text())
    assert record["model_config"]["input"] == "rgbd" and record["init"]["zero_depth_column"] == "backbone.0.weight"
    assert load_weights(tmp_path / "rgbd" / "best.pt")[1].input == "rgbd"
    capsys.readouterr()
    assert main(["eval", "--weights", str(tmp_path / "rgbd" / "best.pt"), "--data", str(data), "--split", "val",
                 "--json", "--no-progress"]) == 0
    assert json.loads(capsys.readouterr().out)["num_images"] == 2
    # Data without depth, and 2D synthesis, say what is missing.
    assert main(["train", "--data", str(no_depth), "--out", str(tmp_path / "x"), "--input", "rgbd", *common]) == 2
    err = capsys.readouterr().err
    assert str(no_depth / "train") in err and "--no-depth" in err
    assert main(["eval", "--weights", str(tmp_path / "rgbd" / "best.pt"), "--data", str(no_depth),
                 "--split", "train", "--no-progress"]) == 2
    assert "no depth image" in capsys.readouterr().err
    assert main(["train", "--synthetic", "--out", str(tmp_path / "y"), "--input", "rgbd", *common]) == 2
    assert "--synthetic (2D synthesis) has none" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_a_run_recorded_before_the_input_field_resumes(data: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    source = DatasetSource(PileDataset(data, split="train"), 0)
    first = train(out, tiny_config(), quick(2), source, progress=False)
    record = json.loads((out / "train.json").read_text())
    for key in ("input", "depth_mean", "depth_std"):
        del record["model_config"][key]
    (out / "train.json").write_text(json.dumps(record))
    assert train(out, tiny_config(), quick(2), source, progress=False, resume=True).history == first.history
    rgbd_source = DatasetSource(PileDataset(data, split="train", with_depth=True), 0)
    with pytest.raises(InvalidArgumentError, match="model_config"):  # another input is another run
        train(out, tiny_config(input="rgbd"), quick(2), rgbd_source, progress=False, resume=True)


# --- data ------------------------------------------------------------------------------------


def test_dataset_yields_rgbd_images_and_the_flip_mirrors_the_depth(data: Path) -> None:
    ds = PileDataset(data, split="train", with_depth=True)
    image, target = ds[0]
    depth = ds.depth(0)
    assert image.shape == (4, H, W) and image.dtype == torch.float32
    np.testing.assert_array_equal(image[3].numpy(), depth)
    assert torch.equal(image[:3], PileDataset(data, split="train")[0][0])
    assert float(image[3].min()) < 1.0  # the objects are nearer than the floor
    flipped, _ = hflip(image, target)
    np.testing.assert_array_equal(flipped[3].numpy(), depth[:, ::-1])
    assert torch.equal(flipped[:3], image[:3].flip(-1))


def test_data_without_depth_is_named(no_depth: Path, data: Path, tmp_path: Path) -> None:
    named = re.escape(str(no_depth / "train")) + ".*no depth image for 'images/000.png'"
    with pytest.raises(AssetFileError, match=named):
        PileDataset(no_depth, split="train", with_depth=True)
    model = build_model(tiny_config(input="rgbd"), seed=0)
    with pytest.raises(AssetFileError, match="--no-depth"):
        predict_dataset(model, PileDataset(no_depth, split="train"))
    assert len(predict_dataset(build_model(tiny_config(), seed=0), PileDataset(no_depth, split="train"))) == 2
    # A depth file named in the annotations but gone from the disk names the file.
    copy = tmp_path / "copy"
    write_rgbd_dataset(copy, two_scenes())
    (copy / "depth" / "001.png").unlink()
    ds = PileDataset(copy, with_depth=True)
    with pytest.raises(AssetFileError, match="001.png"):
        ds[1]


# --- prediction ------------------------------------------------------------------------------


def test_predict_image_needs_a_depth_of_the_images_size() -> None:
    model = build_model(tiny_config(input="rgbd"), seed=0)
    scene = two_scenes()[0]
    with pytest.raises(InvalidArgumentError, match="RGB-D input.*pass the depth"):
        predict_image(model, scene.rgb)
    with pytest.raises(InvalidArgumentError, match=r"depth must be an \(64, 64\) float array.*\(64, 32\)"):
        predict_image(model, scene.rgb, np.ones((H, 32), np.float32))
    with pytest.raises(InvalidArgumentError, match="depth must be"):
        predict_image(model, scene.rgb, np.full((H, W), 1000, np.uint16))  # millimetres, not metres
    depth = scene_depth(scene)
    assert described(predict_image(model, scene.rgb, depth)) != described(predict_image(model, scene.rgb, depth + 0.2))
    rgb = build_model(tiny_config(), seed=0)  # an RGB model ignores a depth
    assert described(predict_image(rgb, scene.rgb, depth)) == described(predict_image(rgb, scene.rgb))


def test_missing_depth_counts_as_the_mean_depth() -> None:
    config = tiny_config(input="rgbd")
    model = build_model(config, seed=0)
    scene = two_scenes()[1]
    depth = scene_depth(scene)
    holes = depth.copy()
    holes[10:20, 5:40] = 0.0
    holes[30, :] = np.nan
    holes[40, 3:9] = np.inf
    filled = depth.copy()
    filled[~np.isfinite(holes) | (holes <= 0)] = config.depth_mean
    assert described(predict_image(model, scene.rgb, holes)) == described(predict_image(model, scene.rgb, filled))
    assert described(predict_image(model, scene.rgb, holes)) != described(predict_image(model, scene.rgb, depth))


# --- weights and perception ------------------------------------------------------------------


def test_weights_keep_the_input_and_old_files_load_as_rgb(tmp_path: Path) -> None:
    model = build_model(tiny_config(input="rgbd"), seed=0)
    path = save_weights(tmp_path / "rgbd.pt", model, metadata={"note": "untrained"})
    loaded, config, _ = load_weights(path)
    assert config.input == "rgbd" and config == model.config and loaded.backbone[0].in_channels == 4
    scene = two_scenes()[0]
    depth = scene_depth(scene)
    assert described(predict_image(loaded, scene.rgb, depth)) == described(predict_image(model, scene.rgb, depth))
    rgb_path = save_weights(tmp_path / "rgb.pt", build_model(tiny_config(), seed=0))
    payload = torch.load(rgb_path, weights_only=True)
    for key in ("input", "depth_mean", "depth_std"):
        del payload["config"][key]
    torch.save(payload, tmp_path / "old.pt")
    old_model, old_config, _ = load_weights(tmp_path / "old.pt")
    assert old_config.input == "rgb" and old_model.backbone[0].in_channels == 3


def test_learned_perception_feeds_the_depth_only_to_an_rgbd_model(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    rgb_image = rng.integers(0, 255, (H, W, 3), dtype=np.uint8)
    near = np.full((H, W, 1), 0.9, np.float32)  # the env's (H, W, 1) metres
    far = rng.uniform(0.6, 1.0, (H, W, 1)).astype(np.float32)

    def perceive(weights: Path, depth: np.ndarray | None) -> list[tuple[int, float, bytes]]:
        obs = {"rgb": rgb_image} if depth is None else {"rgb": rgb_image, "depth": depth}
        perceived = LearnedPerception(weights, score_threshold=0.0).perceive(obs, info={})
        return [(i.class_id, i.score, np.packbits(i.visible).tobytes()) for i in perceived.instances]

    rgbd = save_weights(tmp_path / "rgbd.pt", build_model(tiny_config(input="rgbd"), seed=0))
    a = perceive(rgbd, near)
    assert len(a) >= 2, "the untrained tiny model should detect a few things"
    assert perceive(rgbd, far) != a
    assert perceive(rgbd, near[..., 0]) == a  # (H, W) depth as well
    with pytest.raises(InvalidArgumentError, match="observation has no 'depth'"):
        perceive(rgbd, None)
    rgb = save_weights(tmp_path / "rgb.pt", build_model(tiny_config(), seed=0))
    assert perceive(rgb, near) == perceive(rgb, far) == perceive(rgb, None)
