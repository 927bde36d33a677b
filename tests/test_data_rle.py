"""Tests for pilepick.data.rle: the annotation files' mask codec, against pycocotools."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pycocotools import mask as mask_utils

from pilepick.core.errors import InvalidArgumentError
from pilepick.data.rle import decode_rle, encode_rle

# pycocotools' own decode (used here only to cross-check) trips a NumPy 2 deprecation.
pytestmark = pytest.mark.filterwarnings("ignore:__array__ implementation:DeprecationWarning")


@pytest.mark.parametrize("seed", range(5))
def test_rle_matches_pycocotools(seed: int) -> None:
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(1, 60)), int(rng.integers(1, 60))
    mask = rng.random((h, w)) < rng.random()
    if seed == 0:
        mask = np.ones((h, w), bool)
    rle = encode_rle(mask)
    assert isinstance(rle["counts"], str) and rle["size"] == [h, w]
    json.dumps(rle)
    assert np.array_equal(decode_rle(rle, h, w), mask)
    reference = mask_utils.decode({"size": [h, w], "counts": rle["counts"].encode()})
    assert np.array_equal(reference.astype(bool), mask)


def test_rle_large_runs_round_trip() -> None:
    mask = np.zeros((480, 640), bool)
    mask[100:400, 50:600] = True
    mask[0, 0] = True
    assert np.array_equal(decode_rle(encode_rle(mask), 480, 640), mask)
    assert np.array_equal(decode_rle(encode_rle(~mask), 480, 640), ~mask)


def test_decode_uncompressed_rle() -> None:
    mask = decode_rle({"size": [2, 3], "counts": [1, 2, 3]}, 2, 3)
    # column-major: pixels (0,0) off, (1,0) and (0,1) on, rest off
    assert mask.tolist() == [[False, True, False], [True, False, False]]


@pytest.mark.parametrize(
    ("rle", "match"),
    [
        ({"size": [5, 7], "counts": ""}, "sum to 0"),
        ({"size": [5, 7], "counts": "0"}, "sum to 0"),
        ({"size": [5, 7], "counts": "zzzz"}, "outside"),
        ({"size": [5, 7], "counts": "3"}, "sum to 3"),
        ({"size": [5, 7], "counts": "P"}, "middle of a number"),
        ({"size": [5, 7], "counts": [3, -1, 33]}, "negative"),
        ({"size": [5, 7], "counts": [3, 4]}, "sum to 7"),
        ({"size": [5, 7], "counts": 12}, "str or a list"),
        ({"size": [7, 5], "counts": [35]}, r"\[7, 5\].*\[5, 7\]"),
        ({"counts": [35]}, "'size'"),
        ([1, 2, 3], "RLE dict"),
    ],
)
def test_decode_rejects_malformed_rle(rle: object, match: str) -> None:
    with pytest.raises(InvalidArgumentError, match=match):
        decode_rle(rle, 5, 7)  # type: ignore[arg-type]


def test_encode_rejects_bad_masks() -> None:
    with pytest.raises(InvalidArgumentError, match=r"\(3, 4, 5\)"):
        encode_rle(np.zeros((3, 4, 5), bool))
    with pytest.raises(InvalidArgumentError, match="float"):
        encode_rle(np.zeros((3, 4), np.float32))
    with pytest.raises(InvalidArgumentError, match="value 2"):
        encode_rle(np.full((3, 4), 2, np.uint8))
