"""The README's bring-your-own-objects workflow end to end, at tiny budgets, through the CLI:
your objects -> dataset sim --objects -> train --init <shipped weights> --objects -> bench --weights."""

from __future__ import annotations

import json
from pathlib import Path

import torch

from pilepick.assets import load_objects
from pilepick.assets.demo_set import DEMO_OBJECTS, write_demo_set
from pilepick.cli import main
from pilepick.perception.learned import default_weights_path
from pilepick.segment.weights import load_weights

torch.set_num_threads(2)


def test_your_objects_to_a_fine_tuned_relook_bench(tmp_path: Path) -> None:
    # 1. Your objects: a textured set made with trimesh, in the obj2mjcf layout.
    objects = write_demo_set(tmp_path / "my_objects", [o for o in DEMO_OBJECTS
                                                      if o.name in ("soup_can", "foam_ball", "iron_block")])
    # 2. Annotated piles of them (3 classes, so duplicates fill a 4-object pile).
    data = tmp_path / "data"
    assert main(["dataset", "sim", "--objects", str(objects), "--allow-duplicates", "--num-scenes", "3",
                 "--num-objects", "4", "--val-fraction", "0.34", "--test-fraction", "0", "--out", str(data),
                 "--no-progress"]) == 0
    info = json.loads((data / "train" / "annotations.json").read_text())
    assert [c["name"] for c in info["categories"]] == ["foam_ball", "iron_block", "soup_can"]
    # 3. Fine-tune the shipped 40-class weights to the 3 new classes.
    run = tmp_path / "run"
    assert main(["train", "--data", str(data), "--objects", str(objects), "--init", str(default_weights_path()),
                 "--out", str(run), "--iters", "1", "--batch-size", "1", "--val-every", "1", "--val-images", "1",
                 "--threads", "2", "--no-progress"]) == 0
    model, config, metadata = load_weights(run / "best.pt")
    assert config.num_classes == 3 and metadata["init"]["num_classes"] == 40
    assert any("box_predictor" in k for k in metadata["init"]["reinitialised"])
    # 4. Bench the fine-tuned perception on piles of the same objects.
    out = tmp_path / "bench"
    assert main(["bench", "--perception", "relook", "--weights", str(run / "best.pt"), "--objects", str(objects),
                 "--allow-duplicates", "--num-objects", "4", "--episodes", "1", "--policies", "greedy",
                 "--robot", "floating", "--difficulty", "any", "--workers", "1", "--no-gifs",
                 "--out", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["config"]["objects"] == str(objects.resolve())
    assert len(results["episodes"]) == 1
    assert load_objects(objects).names == ("foam_ball", "iron_block", "soup_can")
