"""The env computes, bit for bit, what it computed when ``fixtures/env_golden.npz`` was recorded: shipped
policies and running trainings depend on its observations, rewards and terminations, so speed work on
it must not change a single bit (see ``make_env_golden.py`` for what is covered)."""

import numpy as np
import pytest

from .make_env_golden import CASES, FIXTURE, record


@pytest.mark.parametrize("case", list(CASES))
def test_rollouts_are_bit_identical_to_the_recorded_ones(case):
    expected = np.load(FIXTURE)
    now = record(case)
    assert sorted(now) == sorted(k for k in expected.files if k.startswith(f"{case}/"))
    for key, value in now.items():
        assert value.dtype == expected[key].dtype and np.array_equal(value, expected[key]), key
