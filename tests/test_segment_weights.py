"""Tests for pilepick.segment.weights: class metadata, the tensor checksum and bad files."""

from __future__ import annotations

import io
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch

from pilepick.core.classes import class_fingerprint, class_mismatches
from pilepick.core.errors import CatalogMismatchError, CorruptFileError, InvalidArgumentError
from pilepick.perception.learned import LearnedPerception
from pilepick.segment.model import build_model
from pilepick.cli import main
from pilepick.segment.weights import (FORMAT_VERSION, half_copy, load_weights, save_weights, state_sha256,
                                      weights_classes)

from segment_helpers import tiny_config

CLASSES = {1: "red_thing", 2: "green_thing", 3: "blue_thing"}


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory):
    path = tmp_path_factory.mktemp("w") / "tiny.pt"
    model = build_model(tiny_config(), seed=0)
    save_weights(path, model, metadata={"note": "untrained"}, classes=CLASSES)
    return path, model


def test_classes_and_their_fingerprint_are_stored(saved) -> None:
    path, model = saved
    loaded, config, metadata = load_weights(path)
    assert weights_classes(metadata) == CLASSES
    assert metadata["class_fingerprint"] == class_fingerprint(CLASSES)
    assert metadata["note"] == "untrained"
    payload = torch.load(path, weights_only=True)
    assert payload["version"] == FORMAT_VERSION == 2
    assert payload["tensor_sha256"] == state_sha256(model.state_dict())
    for name, tensor in model.state_dict().items():
        assert torch.equal(loaded.state_dict()[name], tensor)


def test_class_ids_outside_the_model_are_refused(tmp_path) -> None:
    model = build_model(tiny_config(), seed=0)  # 3 classes
    with pytest.raises(InvalidArgumentError, match=r"\[4\]"):
        save_weights(tmp_path / "x.pt", model, classes={1: "a", 4: "d"})


def test_fingerprint_depends_on_ids_and_names_not_on_order() -> None:
    assert class_fingerprint({2: "b", 1: "a"}) == class_fingerprint({"1": "a", "2": "b"})
    assert class_fingerprint({1: "a", 2: "b"}) != class_fingerprint({1: "b", 2: "a"})
    assert class_mismatches({1: "a", 2: "b"}, {1: "a", 2: "b", 3: "c"}) == []
    assert class_mismatches({1: "a", 2: "b"}, {1: "a", 2: "x"}) == ["2: 'b' != 'x'"]
    assert class_mismatches({1: "a", 5: "e"}, {1: "a"}) == ["5: 'e' missing"]


def _flip_middle(data: bytes, size: int = 4096) -> bytes:
    mid = len(data) // 2
    return data[:mid] + bytes(255 - b for b in data[mid:mid + size]) + data[mid + size:]


def test_a_flipped_block_is_caught_by_the_checksum(saved, tmp_path) -> None:
    path, _ = saved
    bad = tmp_path / "flipped.pt"
    bad.write_bytes(_flip_middle(path.read_bytes()))
    with pytest.raises(CorruptFileError, match="sha256") as err:
        load_weights(bad)
    assert "flipped.pt" in str(err.value)


def test_a_half_copy_is_half_the_size_keeps_the_metadata_and_is_checked(saved, tmp_path) -> None:
    path, model = saved
    half = half_copy(path, tmp_path / "half.pt")
    assert half.stat().st_size < 0.6 * path.stat().st_size
    stored = torch.load(half, weights_only=True)["state_dict"]
    assert all(t.dtype == torch.float16 for t in stored.values() if t.is_floating_point())
    loaded, config, metadata = load_weights(half)
    assert config == model.config and weights_classes(metadata) == CLASSES and metadata["note"] == "untrained"
    assert metadata["half_of"]["weights"] == "tiny.pt"
    for name, tensor in model.state_dict().items():  # float32 again, rounded to float16
        assert loaded.state_dict()[name].dtype == tensor.dtype
        torch.testing.assert_close(loaded.state_dict()[name], tensor, rtol=1e-3, atol=1e-4)
    images = [torch.rand(3, 64, 64, generator=torch.Generator().manual_seed(0))]
    with torch.no_grad():
        a, b = model.eval()(images)[0], loaded(images)[0]
    torch.testing.assert_close(b["scores"][:5], a["scores"][:5], rtol=0, atol=1e-3)
    bad = tmp_path / "half_flipped.pt"
    bad.write_bytes(_flip_middle(half.read_bytes(), 512))
    with pytest.raises(CorruptFileError, match="sha256"):
        load_weights(bad)


def test_weights_command_describes_a_file_and_writes_its_half_copy(saved, tmp_path, capsys) -> None:
    path, _ = saved
    assert main(["weights", str(path), "--half", str(tmp_path / "h.pt")]) == 0
    out = capsys.readouterr().out
    assert "3 classes" in out and class_fingerprint(CLASSES) in out and "float16" in out
    assert load_weights(tmp_path / "h.pt")[2]["half_of"]["sha256"]
    assert main(["weights", str(tmp_path / "missing.pt")]) == 2
    assert "missing.pt" in capsys.readouterr().err


@pytest.mark.parametrize("make, expected", [
    (lambda data: b"", "empty"),
    (lambda data: data[: len(data) // 3], "truncated"),
    (lambda data: np.random.default_rng(0).bytes(5000), "truncated or not a torch file"),
])
def test_empty_truncated_and_random_files_say_what_is_wrong(saved, tmp_path, make, expected) -> None:
    path, _ = saved
    bad = tmp_path / "bad.pt"
    bad.write_bytes(make(path.read_bytes()))
    with pytest.raises(CorruptFileError) as err:
        load_weights(bad)
    message = str(err.value)
    assert expected in message and "bad.pt" in message and "save_weights" in message
    assert not message.rstrip().endswith(":")  # never "cannot be read: " with nothing after it


def test_learned_perception_refuses_an_env_with_other_classes(saved) -> None:
    path, _ = saved
    perception = LearnedPerception(path, score_threshold=0.0)
    assert perception.classes == CLASSES
    perception.check_catalog({1: "red_thing", 2: "green_thing", 3: "blue_thing", 4: "more"})  # a superset: fine
    other = {1: "red_thing", 2: "blue_thing", 3: "green_thing"}
    with pytest.raises(CatalogMismatchError) as err:
        perception.check_catalog(other, "catalog X")
    message = str(err.value)
    assert "catalog X" in message and class_fingerprint(CLASSES) in message and class_fingerprint(other) in message
    obs = {"rgb": np.zeros((64, 64, 3), np.uint8), "target": 1}
    info = {"catalog": {"root": "/somewhere/else", "fingerprint": class_fingerprint(other), "classes": other}}
    with pytest.raises(CatalogMismatchError, match="/somewhere/else"):
        perception.perceive(obs, info)
    same = {"catalog": {"root": "/here", "fingerprint": class_fingerprint(CLASSES), "classes": CLASSES}}
    perception.perceive(obs, same)  # the weights' own classes: no error


def test_bench_refuses_weights_of_other_classes_before_running(saved) -> None:
    from pilepick.bench.episode import BenchConfig
    from pilepick.perception.registry import check_perception

    path, _ = saved  # classes red/green/blue_thing as ids 1-3; the default catalog names them otherwise
    with pytest.raises(CatalogMismatchError, match="red_thing"):
        BenchConfig(episodes=1, policies=("occlusion",), perception="relook", weights=str(path))
    check_perception("relook", classes={**CLASSES, 4: "extra"}, weights=str(path))  # same ids: fine


def _crafted(saved, tmp_path, change) -> Path:
    """A copy of the saved file whose payload ``change`` edits (its checksum recomputed: only the edit is wrong)."""
    path, _ = saved
    payload = torch.load(path, weights_only=True)
    change(payload)
    payload["tensor_sha256"] = state_sha256({k: v for k, v in payload["state_dict"].items()
                                             if isinstance(v, torch.Tensor)})
    bad = tmp_path / "crafted.pt"
    torch.save(payload, bad)
    return bad


@pytest.mark.parametrize("change, expected", [
    (lambda p: p["state_dict"].update(extra=3), "state_dict entry 'extra' holding a int, expected a tensor"),
    (lambda p: p["metadata"].update(score_threshold="high"), "metadata score_threshold 'high', expected a number"),
    (lambda p: p["metadata"].update(score_threshold=1.5), "metadata score_threshold 1.5"),
    (lambda p: p["metadata"].update(classes="nonsense"), "metadata classes 'nonsense', expected a mapping"),
    (lambda p: p["metadata"].update(classes={"one": "a"}), "metadata classes {'one': 'a'}"),
    (lambda p: p["metadata"].update(val=[0.5]), "metadata val [0.5], expected a mapping"),
    (lambda p: p["metadata"].update(data={"image_size": "big"}), "metadata data.image_size 'big'"),
])
def test_crafted_state_and_metadata_are_refused_as_corrupt(saved, tmp_path, change, expected) -> None:
    bad = _crafted(saved, tmp_path, change)
    with pytest.raises(CorruptFileError, match="crafted.pt") as err:
        load_weights(bad)
    assert expected in str(err.value)


def test_eval_and_bench_refuse_crafted_metadata_in_one_line(saved, tmp_path, capsys) -> None:
    high = _crafted(saved, tmp_path, lambda p: p["metadata"].update(score_threshold="high"))
    assert main(["eval", "--weights", str(high), "--data", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err
    assert "score_threshold 'high'" in err and "Traceback" not in err
    nonsense = _crafted(saved, tmp_path, lambda p: p["metadata"].update(classes="nonsense"))
    assert main(["bench", "--perception", "relook", "--weights", str(nonsense), "--episodes", "1"]) == 2
    err = capsys.readouterr().err
    assert "classes 'nonsense'" in err and "Traceback" not in err


def test_an_unloadable_file_is_never_advised_to_load_with_weights_only_false(tmp_path) -> None:
    class Code:  # a pickle that would call a function on loading
        def __reduce__(self):
            return (print, ("ran",))

    cases = {"random.pt": np.random.default_rng(0).bytes(5000), "code.pt": pickle.dumps({"x": Code()})}
    buffer = io.BytesIO()
    torch.save({"x": Code()}, buffer)
    cases["torch_code.pt"] = buffer.getvalue()
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(CorruptFileError) as err:
            load_weights(tmp_path / name)
        message = str(err.value)
        assert "weights_only" not in message and "safe_globals" not in message, message
        assert name in message and "never code" in message
