from __future__ import annotations

import numpy as np
import pytest

from pilepick.core.errors import AssetFileError, InvalidArgumentError
from pilepick.perception.learned import TARGET_SCORE_THRESHOLD, LearnedPerception
from pilepick.segment.config import SegmenterConfig
from pilepick.segment.model import build_model
from pilepick.segment.weights import save_weights


def _tiny(tmp_path):
    config = SegmenterConfig.cpu(3, variant="relook", base_width=8, min_size=64, max_size=96,
                                 anchor_sizes=(16, 32, 64), rpn_hidden_channels=32, mask_channels=32,
                                 rois_per_image=32, rpn_pre_nms_test=300, rpn_post_nms_test=30)
    return save_weights(tmp_path / "tiny.pt", build_model(config, seed=0), config, {"note": "untrained"})


def test_learned_perception_uses_only_rgb_and_is_deterministic(tmp_path):
    path = _tiny(tmp_path)
    perception = LearnedPerception(path, score_threshold=0.0)
    rng = np.random.default_rng(0)
    obs = {"rgb": rng.integers(0, 255, (64, 96, 3), dtype=np.uint8), "depth": np.ones((64, 96), np.float32),
           "target": 1}
    a = perception.perceive(obs, info={})  # no ground truth needed
    b = perception.perceive(obs, info={})
    assert not a.exact  # predicted masks: the planner reads them as such
    assert len(a.instances) == len(b.instances)
    for x, y in zip(a.instances, b.instances):
        assert x.class_id == y.class_id and np.array_equal(x.visible, y.visible)
        assert x.visible.shape == (64, 96) and not (x.visible & x.occluded).any()
    assert a.status.occludes.shape == (len(a.instances), len(a.instances))
    assert len(a.instances) >= 2, "the untrained tiny model should detect a few things"
    # Everything but the image changed: depth, bin mask, target (with score_threshold 0.0 the
    # target's own threshold, min(0.0, ...), changes nothing), and junk ground truth in info.
    other = {"rgb": obs["rgb"].copy(), "depth": rng.uniform(0.3, 1.2, (64, 96)).astype(np.float32),
             "target": 2, "bin_mask": rng.integers(0, 2, (64, 96), dtype=np.int8)}
    c = perception.perceive(other, info={"ground_truth": "not used", "target_index": 0})
    assert _described(c) == _described(a)
    np.testing.assert_array_equal(c.status.occludes, a.status.occludes)
    # The image does matter.
    flipped = perception.perceive({**obs, "rgb": obs["rgb"][::-1].copy()}, info={})
    assert _described(flipped) != _described(a)


def _described(perceived) -> list[tuple[int, float, bytes, bytes]]:
    """Class, score and mask bytes of each instance, in order."""
    return [(i.class_id, i.score, np.packbits(i.visible).tobytes(), np.packbits(i.occluded).tobytes())
            for i in perceived.instances]


def test_missing_weights_say_how_to_get_them(tmp_path):
    with pytest.raises(AssetFileError, match="train"):
        LearnedPerception(tmp_path / "nope.pt")


def test_target_detections_are_kept_down_to_their_own_threshold(tmp_path):
    path = _tiny(tmp_path)
    rng = np.random.default_rng(0)
    obs = {"rgb": rng.integers(0, 255, (64, 96, 3), dtype=np.uint8), "depth": np.ones((64, 96), np.float32)}
    everything = LearnedPerception(path, score_threshold=0.0).perceive({**obs, "target": 1}, {})
    assert len(everything.instances) >= 4, "the untrained tiny model should detect a few things"
    scores = sorted(i.score for i in everything.instances)
    high = scores[len(scores) // 2]
    obs["target"] = min(everything.instances, key=lambda i: i.score).class_id  # a weak target
    assert LearnedPerception(path, score_threshold=high).target_score_threshold == TARGET_SCORE_THRESHOLD
    strict = LearnedPerception(path, score_threshold=high, target_score_threshold=None).perceive(obs, {})
    lenient = LearnedPerception(path, score_threshold=high, target_score_threshold=0.0).perceive(obs, {})
    assert [(i.class_id, i.score) for i in strict.instances] == [
        (i.class_id, i.score) for i in everything.instances if i.score >= high]
    assert [(i.class_id, i.score) for i in lenient.instances] == [
        (i.class_id, i.score) for i in everything.instances if i.score >= high or i.class_id == obs["target"]]
    assert len(lenient.instances) > len(strict.instances)
    assert lenient.status.occludes.shape == (len(lenient.instances),) * 2
    with pytest.raises(InvalidArgumentError, match="target_score_threshold"):
        LearnedPerception(path, target_score_threshold=1.5)


def test_precision_option_runs_bf16_and_names_a_bad_value(tmp_path):
    path = _tiny(tmp_path)
    rng = np.random.default_rng(1)
    obs = {"rgb": rng.integers(0, 255, (64, 96, 3), dtype=np.uint8), "target": 1}
    assert LearnedPerception(path).precision == "fp32"
    low = LearnedPerception(path, score_threshold=0.0, precision="bf16")
    perceived = low.perceive(obs, {})
    assert len(perceived.instances) >= 2
    assert all(isinstance(i.score, float) and i.visible.dtype == np.bool_ for i in perceived.instances)
    with pytest.raises(InvalidArgumentError, match="'fp16'"):
        LearnedPerception(path, precision="fp16")


def test_find_target_reports_the_best_guess_of_the_target(tmp_path):
    path = _tiny(tmp_path)
    rng = np.random.default_rng(2)
    obs = {"rgb": rng.integers(0, 255, (64, 96, 3), dtype=np.uint8), "target": 3}
    assert LearnedPerception(path).find_target is False
    plain = LearnedPerception(path, score_threshold=1.0, target_score_threshold=None).perceive(obs, {})
    assert plain.instances == ()
    finder = LearnedPerception(path, score_threshold=1.0, target_score_threshold=None, find_target=True)
    found = finder.perceive(obs, {})
    assert [i.class_id for i in found.instances] == [3] and found.instances[0].score < 1.0
    assert finder.perceive({"rgb": obs["rgb"]}, {}).instances == ()  # no target: nothing to find
    with pytest.raises(InvalidArgumentError, match="find_target"):
        LearnedPerception(path, find_target="yes")


def test_proposals_set_how_many_rois_the_box_head_scores(tmp_path):
    path = _tiny(tmp_path)  # its config keeps 30 proposals at test time
    rng = np.random.default_rng(3)
    obs = {"rgb": rng.integers(0, 255, (64, 96, 3), dtype=np.uint8), "target": 1}
    counts = {}
    for proposals in (None, 5, 60):
        perception = LearnedPerception(path, score_threshold=0.0, proposals=proposals)
        seen = []
        perception.model.rpn.register_forward_hook(lambda m, i, out: seen.append(len(out[0][0])))
        perceived = perception.perceive(obs, {})
        counts[proposals] = (seen[0], perception.config.rpn_post_nms_test, len(perceived.instances))
    assert counts[None][:2] == (30, 30) and counts[5][:2] == (5, 5) and counts[60][1] == 60
    assert 30 < counts[60][0] <= 60  # as many as NMS leaves, up to the new count
    assert counts[5][2] <= 3 * 5 and counts[5][2] < counts[None][2]  # at most one per proposal and class
    for bad in (0, 2.5, True):
        with pytest.raises(InvalidArgumentError, match="proposals"):
            LearnedPerception(path, proposals=bad)


def test_occluded_bias_grows_the_perceived_occluded_masks(tmp_path):
    path = _tiny(tmp_path)
    obs = {"rgb": np.random.default_rng(3).integers(0, 255, (64, 96, 3), dtype=np.uint8), "target": 1}
    plain = LearnedPerception(path, score_threshold=0.0).perceive(obs, {})
    biased = LearnedPerception(path, score_threshold=0.0, occluded_bias=4.0)
    assert biased.config.occluded_logit_bias == 4.0
    grown = biased.perceive(obs, {})
    assert [i.score for i in grown.instances] == [i.score for i in plain.instances]
    assert sum(i.occluded.sum() for i in grown.instances) > sum(i.occluded.sum() for i in plain.instances)
    with pytest.raises(InvalidArgumentError, match="occluded_logit_bias"):
        LearnedPerception(path, occluded_bias=float("inf"))


def test_an_image_of_another_size_than_the_training_images_warns_once(tmp_path):
    config = SegmenterConfig.cpu(3, variant="relook", base_width=8, min_size=64, max_size=96,
                                 anchor_sizes=(16, 32, 64), rpn_hidden_channels=32, mask_channels=32)
    path = save_weights(tmp_path / "sized.pt", build_model(config, seed=0), config,
                        {"data": {"kind": "dataset", "images": 1, "image_size": [96, 64]}})
    perception = LearnedPerception(path, score_threshold=0.5)
    assert perception.image_size == (96, 64)
    same = {"rgb": np.zeros((64, 96, 3), np.uint8), "target": 1}
    other = {"rgb": np.zeros((96, 128, 3), np.uint8), "target": 1}
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        perception.perceive(same, info={})  # the training size: silent
    with pytest.warns(UserWarning, match="trained on 96x64 images; this observation is 128x96"):
        perception.perceive(other, info={})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        perception.perceive(other, info={})  # once per size
    assert LearnedPerception(_tiny(tmp_path)).image_size is None  # not recorded: nothing to check
