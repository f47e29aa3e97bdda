"""The single-clip imitation env (``anima imitate``) computes, bit for bit, what commit c1277ed computed:
policies trained on that commit keep working now that the same env also tracks clip libraries."""

import numpy as np
import pytest

from .make_walk_fixture import FIXTURE, record


@pytest.mark.parametrize("rfc", ["implicit", "none", "explicit"])
def test_walk_observations_and_rewards_are_bit_identical_to_c1277ed(rfc):
    expected = np.load(FIXTURE)
    now = record(rfc)
    for key, value in now.items():
        assert np.array_equal(value, expected[key]), key
