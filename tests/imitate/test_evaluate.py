"""Evaluation on a hand-made policy: residual force and torque magnitudes, percent of body weight, and
the same episode with the residual forces zeroed."""

import numpy as np
import pytest
import torch

from anima.imitate.config import ImitateConfig
from anima.imitate.evaluate import body_weight_newtons, evaluate, run_episode
from anima.sim.imitation import ImitationEnv


class FixedResidualPolicy:
    """Tracks the reference open loop (zero PD offsets) and pushes the root with a fixed wrench."""

    def __init__(self, num_hinges: int, wrench: list[float]):
        self.action = torch.tensor(np.concatenate([np.zeros(num_hinges), wrench]), dtype=torch.float32)

    def mean_action(self, obs: np.ndarray) -> torch.Tensor:
        return self.action.expand(len(obs), -1)


@pytest.fixture(scope="module")
def env():
    return ImitationEnv(ImitateConfig().env_config())


def test_residual_magnitudes_and_the_unaided_rerun(env):
    policy = FixedResidualPolicy(env.vec.num_hinges, [0.0, 0.0, 0.8, 0.0, 0.3, 0.4])
    helped = run_episode(policy, env)
    unaided = run_episode(policy, env, residual=False)
    assert helped.residual_force == pytest.approx(80.0) and helped.residual_torque == pytest.approx(50.0)
    assert unaided.residual_force == 0.0 and unaided.residual_torque == 0.0
    assert not np.allclose(helped.sim_qpos[:5], unaided.sim_qpos[:5])  # the push changed the motion


def test_evaluate_reports_the_residual_as_percent_of_body_weight(env):
    cfg = ImitateConfig()
    policy = FixedResidualPolicy(env.vec.num_hinges, [0.0, 0.0, 0.8, 0.0, 0.0, 0.0])
    metrics = evaluate(cfg, policy, episodes=1)
    weight = body_weight_newtons(env)
    assert weight == pytest.approx(9.81 * env.model.body_subtreemass[0], rel=1e-3)
    assert metrics["residual_force_pct_weight"] == pytest.approx(100 * 80.0 / weight)
    assert metrics["residual_torque_nm"] == 0.0
    assert metrics["success_rate"] == 0.0 and metrics["success_rate_no_residual"] == 0.0  # open loop falls
