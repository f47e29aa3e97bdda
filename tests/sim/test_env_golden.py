"""The env computes what it computed when ``fixtures/env_golden.npz`` was recorded: shipped policies and
running trainings depend on its observations, rewards and terminations, so speed work on it must not
change them (see ``make_env_golden.py`` for what is covered).

The fixture was recorded on an Intel CPU. MuJoCo's and numpy's compiled kernels round differently on other
CPUs (an AMD EPYC gives differences of ~1e-16 in the observations growing to ~1e-11 in the velocities over
the 14 steps), so floats are compared to a relative 1e-8 (any change of a formula, a constant, a frame or a
sign moves them far more), flags, counts and reset worlds exactly. ``ANIMA_GOLDEN_EXACT=1`` asks for bit
identity, for speed work on the machine that recorded the fixture (or after re-recording it there at the
reference commit)."""

import os

import numpy as np
import pytest

from .make_env_golden import CASES, FIXTURE, record

EXACT = os.environ.get("ANIMA_GOLDEN_EXACT") == "1"


def assert_same(value: np.ndarray, expected: np.ndarray, key: str) -> None:
    assert value.dtype == expected.dtype and value.shape == expected.shape, key
    if EXACT or not np.issubdtype(value.dtype, np.floating):
        assert np.array_equal(value, expected), key
    else:
        np.testing.assert_allclose(value, expected, rtol=1e-8, atol=1e-9, err_msg=key)


@pytest.mark.parametrize("case", list(CASES))
def test_rollouts_are_the_recorded_ones(case):
    expected = np.load(FIXTURE)
    now = record(case)
    assert sorted(now) == sorted(k for k in expected.files if k.startswith(f"{case}/"))
    for key, value in now.items():
        assert_same(value, expected[key], key)


def test_the_comparison_sees_a_change_of_one_part_in_a_million():
    """The tolerance is far below what a real change of the env does: one observation scaled by 1 + 1e-6
    fails it."""
    expected = np.load(FIXTURE)["imitation_implicit/obs"]
    changed = expected.copy()
    changed[3, 1, 7] *= 1 + 1e-6
    with pytest.raises(AssertionError):
        assert_same(changed, expected, "obs")
    assert_same(expected.copy(), expected, "obs")
