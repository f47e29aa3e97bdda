"""The env computes what it computed when ``fixtures/env_golden.npz`` was recorded: shipped policies and
running trainings depend on its observations, rewards and terminations, so speed work on it must not
change them (see ``make_env_golden.py`` for what is covered, ``tests/golden.py`` for the comparison)."""

import numpy as np
import pytest

from tests.golden import assert_same

from .make_env_golden import CASES, FIXTURE, record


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
