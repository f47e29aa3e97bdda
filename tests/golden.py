"""Comparison of a rollout with a recorded fixture (the env golden tests of ``tests/sim`` and ``tests/track``).

The fixtures were recorded on an Intel CPU. MuJoCo's and numpy's compiled kernels round differently on other
CPUs (an AMD EPYC gives differences of ~1e-16 in the observations growing to ~1e-11 in the velocities over
a short rollout), so floats are compared to a relative 1e-8 (any change of a formula, a constant, a frame or
a sign moves them far more), flags, counts and reset worlds exactly. ``ANIMA_GOLDEN_EXACT=1`` asks for bit
identity, for speed work on the machine that recorded the fixtures (or after re-recording them there at
the reference commit)."""

import os

import numpy as np

EXACT = os.environ.get("ANIMA_GOLDEN_EXACT") == "1"


def assert_same(value: np.ndarray, expected: np.ndarray, key: str) -> None:
    assert value.dtype == expected.dtype and value.shape == expected.shape, key
    if EXACT or not np.issubdtype(value.dtype, np.floating):
        assert np.array_equal(value, expected), key
    else:
        np.testing.assert_allclose(value, expected, rtol=1e-8, atol=1e-9, err_msg=key)
