"""The rollout runner resets the envs that finished a step with one ``reset_many`` call when the batched env
has it, and records exactly what it records with ``reset_one`` per env."""

from __future__ import annotations

import numpy as np

from anima.rl.policies import GaussianMLPPolicy
from anima.rl.rollout import BatchedEnvFn, EnvRunner
from tests.rl.rl_testenvs import Line


class LineResetMany(Line):
    """``Line`` with batched resets; remembers the worlds of each call."""

    def __init__(self, num_envs: int):
        super().__init__(num_envs)
        self.calls: list[list[int]] = []

    def reset_many(self, ids: np.ndarray) -> np.ndarray:
        self.calls.append(ids.tolist())
        self.x[ids] = self.t[ids] = 0.0
        return self.observe()[ids]


def test_reset_many_records_what_reset_one_records():
    policy = GaussianMLPPolicy(2, 1, hidden=(8,), value_hidden=(8,), log_std=0.5)
    one, many = (EnvRunner(BatchedEnvFn(kind), 4, seed=3) for kind in (Line, LineResetMany))
    for iteration in range(2):
        many.env.calls.clear()
        a, b = one.collect(policy, iteration, 12), many.collect(policy, iteration, 12)
        for field in ("obs", "actions", "log_probs", "rewards", "terminated", "truncated", "last_obs", "final_obs",
                      "final_index"):
            np.testing.assert_array_equal(getattr(b, field), getattr(a, field), field)
        assert b.episodes == a.episodes
        finished = b.terminated | b.truncated  # [steps, envs]
        assert many.env.calls == [np.flatnonzero(row).tolist() for row in finished if row.any()]  # one call a step
    assert any(len(call) > 1 for call in many.env.calls)  # several envs finished at once: reset together
