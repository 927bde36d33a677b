"""Action validation of PilePick-v0 (hypothesis): whatever is not a (row, col) pair of integers
inside the image raises InvalidArgumentError (a ValueError) naming it, before any pick; valid
actions are exactly the action space's."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pilepick.env.pilepick_env import PilePickEnv
from pilepick.core.errors import InvalidArgumentError

H, W = 48, 64
SETTINGS = settings(max_examples=40, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def env():
    env = PilePickEnv(robot="floating", num_objects=3, width=W, height=H)
    env.reset(seed=0)
    yield env
    env.close()


def _refused(env, action) -> str:
    with pytest.raises(ValueError) as err:
        env.step(action)
    assert isinstance(err.value, InvalidArgumentError)
    return str(err.value)


@SETTINGS
@given(st.integers(-10_000, 10_000), st.integers(-10_000, 10_000))
def test_integer_pairs_are_valid_exactly_inside_the_image(env, row, col):
    action = np.array([row, col], np.int64)
    inside = 0 <= row < H and 0 <= col < W
    assert env.action_space.contains(action) == inside
    if not inside:
        message = _refused(env, action)
        assert str([row, col]) in message and f"[0, {H})" in message and f"[0, {W})" in message


@SETTINGS
@given(st.lists(st.integers(0, 10), min_size=0, max_size=5).filter(lambda a: len(a) != 2))
def test_other_shapes_are_refused(env, action):
    assert f"shape ({len(action)},)" in _refused(env, np.array(action, np.int64))


@SETTINGS
@given(st.tuples(st.floats(0, H - 1, allow_nan=False), st.floats(0, W - 1, allow_nan=False)))
def test_non_integers_are_refused(env, action):
    assert "float64" in _refused(env, np.array(action, np.float64))


def test_refused_actions_are_not_picks(env):
    for bad in ([H, 0], [0, W], [-1, 3], [1.5, 2.0], [1, 2, 3]):
        _refused(env, np.array(bad))
    _, _, _, _, info = env.step(np.array([H // 2, W // 2]))
    assert info["scores"]["num_picks"] == 1
