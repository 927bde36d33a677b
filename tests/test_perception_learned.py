from __future__ import annotations

import numpy as np
import pytest

from pilepick.errors import AssetFileError
from pilepick.perception.learned import LearnedPerception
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
    assert len(a.instances) == len(b.instances)
    for x, y in zip(a.instances, b.instances):
        assert x.class_id == y.class_id and np.array_equal(x.visible, y.visible)
        assert x.visible.shape == (64, 96) and not (x.visible & x.occluded).any()
    assert a.status.occludes.shape == (len(a.instances), len(a.instances))


def test_missing_weights_say_how_to_get_them(tmp_path):
    with pytest.raises(AssetFileError, match="train"):
        LearnedPerception(tmp_path / "nope.pt")
