"""RLE round trips of pilepick.data.rle on random masks (hypothesis), checked against
pycocotools and against the run lengths counted by hand."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
import pytest
from pycocotools import mask as mask_utils

from pilepick.data.rle import decode_rle, encode_rle

masks = st.tuples(st.integers(1, 17), st.integers(1, 23)).flatmap(
    lambda shape: arrays(np.bool_, shape, elements=st.booleans()))


def _runs(mask: np.ndarray) -> list[int]:
    """Column-major run lengths, starting with a (possibly empty) run of zeros."""
    flat = mask.T.reshape(-1)
    runs, value, count = [], False, 0
    for v in flat:
        if v == value:
            count += 1
        else:
            runs.append(count)
            value, count = bool(v), 1
    runs.append(count)
    return runs


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # pycocotools' decode on numpy 2
@settings(max_examples=50, deadline=None, database=None)
@given(masks)
def test_rle_round_trips(mask):
    h, w = mask.shape
    rle = encode_rle(mask)
    assert rle["size"] == [h, w] and isinstance(rle["counts"], str)
    np.testing.assert_array_equal(decode_rle(rle, h, w), mask)
    np.testing.assert_array_equal(decode_rle({"size": [h, w], "counts": rle["counts"].encode()}, h, w), mask)
    # uncompressed run lengths decode to the same mask, and pycocotools agrees on area and pixels
    np.testing.assert_array_equal(decode_rle({"size": [h, w], "counts": _runs(mask)}, h, w), mask)
    coco = {"size": [h, w], "counts": rle["counts"].encode()}
    assert int(mask_utils.area(coco)) == int(mask.sum())
    np.testing.assert_array_equal(mask_utils.decode(coco).astype(bool), mask)
