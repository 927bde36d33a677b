"""Tests for pilepick.core.checks: the shared argument checks."""

from __future__ import annotations

import numpy as np
import pytest

from pilepick.core.checks import IMAGE_SUFFIXES, as_binary_mask, check_bool, check_positive_int, check_threshold
from pilepick.core.errors import InvalidArgumentError


def test_binary_mask_accepts_bool_integers_lists_and_floats_when_asked() -> None:
    mask = as_binary_mask("m", [[0, 1], [1, 0]])
    assert mask.dtype == np.bool_ and mask.tolist() == [[False, True], [True, False]]
    stack = as_binary_mask("m", np.eye(3, dtype=np.float32)[None], ndim=3, allow_float=True)
    assert stack.shape == (1, 3, 3) and stack.flags.c_contiguous and stack[0, 1, 1]
    view = np.zeros((4, 4), bool)[:, ::2]
    assert as_binary_mask("m", view).flags.c_contiguous


@pytest.mark.parametrize(
    ("mask", "kwargs", "match"),
    [
        (np.zeros((2, 2, 2), bool), {}, r"m must be an \(H, W\) array, got shape \(2, 2, 2\)"),
        (np.zeros((2, 2), bool), {"ndim": 3}, r"m must be an \(N, H, W\) array"),
        (None, {}, "got NoneType"),
        (np.zeros((2, 2), np.float32), {}, "bool \\(or integer 0/1\\), got dtype float32"),
        (np.zeros((2, 2), object), {"allow_float": True}, "got dtype object"),
        (np.full((2, 2), 0.5, np.float32), {"allow_float": True}, "found value 0.5"),
        (np.full((2, 2), -1, np.int64), {}, "found value -1"),
    ],
)
def test_binary_mask_rejects(mask: object, kwargs: dict, match: str) -> None:
    with pytest.raises(InvalidArgumentError, match=match):
        as_binary_mask("m", mask, **kwargs)


def test_threshold_and_positive_int() -> None:
    assert check_threshold("t", 1) == 1.0 and isinstance(check_threshold("t", np.float32(0.5)), float)
    for bad in (-0.1, 1.5, float("nan"), True, "0.3"):
        with pytest.raises(InvalidArgumentError, match="t must"):
            check_threshold("t", bad)  # type: ignore[arg-type]
    check_positive_int("n", 3)
    for bad in (0, -1, 2.0, True):
        with pytest.raises(InvalidArgumentError, match=f"n must be an int >= 1, got {bad!r}"):
            check_positive_int("n", bad)


def test_one_image_suffix_list() -> None:
    assert all(s.startswith(".") and s == s.lower() for s in IMAGE_SUFFIXES)
    assert {".png", ".jpg", ".jpeg"} <= set(IMAGE_SUFFIXES)


def test_check_bool_takes_only_true_and_false():
    assert check_bool("flag", True) is True and check_bool("flag", False) is False
    for bad in (1, 0, "yes", None):
        with pytest.raises(InvalidArgumentError, match=f"flag must be True or False, got {bad!r}"):
            check_bool("flag", bad)


def test_check_finite_takes_numbers_and_names_the_rest() -> None:
    from pilepick.core.checks import check_finite

    assert check_finite("bias", 2) == 2.0 and check_finite("bias", np.float32(-0.5)) == -0.5
    for bad in (float("nan"), float("inf"), -float("inf"), True, "1", None):
        with pytest.raises(InvalidArgumentError, match="bias must be a finite number"):
            check_finite("bias", bad)
