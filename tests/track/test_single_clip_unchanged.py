"""The single-clip imitation env (``anima imitate``) computes what commit c1277ed computed (to 1e-8 across
CPUs, bit for bit with ``ANIMA_GOLDEN_EXACT=1``: ``tests/golden.py``): policies trained on that commit keep
working now that the same env also tracks clip libraries."""

import numpy as np
import pytest

from tests.golden import assert_same

from .make_walk_fixture import FIXTURE, record


@pytest.mark.parametrize("rfc", ["implicit", "none", "explicit"])
def test_walk_observations_and_rewards_are_those_of_c1277ed(rfc):
    expected = np.load(FIXTURE)
    now = record(rfc)
    for key, value in now.items():
        assert_same(value, expected[key], key)
