"""The shipped relook weights (assets/weights/relook.pt): they load, fit the catalog, and predict
the same masks every time."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pilepick.assets import load_catalog
from pilepick.perception.learned import LearnedPerception, default_weights_path
from pilepick.sim.ground_truth import render_ground_truth
from pilepick.sim.pile import make_pile
from pilepick.sim.render import SceneRenderer


@pytest.fixture(scope="module")
def perception() -> LearnedPerception:
    torch.set_num_threads(2)
    return LearnedPerception()


def test_shipped_weights_fit_the_catalog_and_are_small(perception: LearnedPerception) -> None:
    path = default_weights_path()
    assert path.stat().st_size < 25 * 2**20
    catalog = load_catalog()
    assert perception.config.variant == "relook"
    assert perception.config.num_classes == max(m.class_id for m in catalog)
    meta = perception.metadata
    assert 0.0 < perception.score_threshold < 1.0 and meta["score_threshold"] == perception.score_threshold
    # iterations of this run and of the run its --init weights came from
    assert meta["iteration"] + ((meta.get("init") or {}).get("iteration") or 0) >= 1000
    assert meta["val"]["mpq"] > 0.0


def test_shipped_weights_know_the_catalog_classes(perception: LearnedPerception) -> None:
    catalog = load_catalog()
    assert perception.classes == catalog.classes  # ids and names, as the env's info["catalog"] has them
    assert perception.metadata["class_fingerprint"] == catalog.fingerprint
    perception.check_catalog(catalog.classes)  # no error


def test_shipped_weights_predict_deterministically_and_find_the_pile(perception: LearnedPerception) -> None:
    pile = make_pile(seed=424242, num_objects=10)
    renderer = SceneRenderer(pile.scene)
    try:
        rgb = renderer.rgb("top")
        truth = render_ground_truth(renderer)
    finally:
        renderer.close()
    obs = {"rgb": rgb}
    first, second = perception.perceive(obs, {}), perception.perceive(obs, {})
    assert len(first.instances) == len(second.instances)
    for a, b in zip(first.instances, second.instances):
        assert a.class_id == b.class_id and a.score == b.score
        assert np.array_equal(a.visible, b.visible) and np.array_equal(a.occluded, b.occluded)
    # A trained model: several of the pile's objects found with the right class and a good mask.
    found = 0
    for obj in truth.instances:
        class_id, vis = obj.class_id, obj.visible
        for inst in first.instances:
            inter = np.count_nonzero(inst.visible & vis)
            union = np.count_nonzero(inst.visible | vis)
            if inst.class_id == class_id and union and inter / union >= 0.5:
                found += 1
                break
    assert found >= 6, found  # 8 of 10 with these weights (4 with the 3,500-iteration ones); untrained: 0
