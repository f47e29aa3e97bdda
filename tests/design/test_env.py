"""The three-stage design env: stage switching, zero transform rewards, fixed designs, registry errors."""

from __future__ import annotations

import numpy as np
import pytest

from anima.design.envs import ATTRIBUTE, EXECUTION, SKELETON, DesignEnv, env_names, get_spec
from anima.design.graph import ADD_JOINT
from anima.errors import ConfigError


@pytest.mark.parametrize("name", env_names())
def test_stage_switching(name):
    env = DesignEnv(name)
    obs, _ = env.reset(seed=0)
    for _t in range(5):
        assert obs["stage"] == SKELETON
        assert not obs["sim"].any()
        obs, r, term, trunc, _ = env.step(np.full(len(obs["parent"]), ADD_JOINT))
        assert r == 0.0 and not term and not trunc
    assert obs["stage"] == ATTRIBUTE
    n = len(obs["parent"])
    assert n > get_spec(name).initial(get_spec(name).space).num_nodes  # the skeleton grew
    obs, r, term, trunc, _ = env.step(np.zeros((n, env.spec.space.attr_dim)))
    assert r == 0.0 and obs["stage"] == EXECUTION
    assert obs["sim"][0].any()
    steps, done = 0, False
    while not done:
        obs, r, term, trunc, _info = env.step(np.zeros(env.num_controls))
        assert np.isfinite(r) and obs["stage"] == EXECUTION
        steps += 1
        done = term or trunc
    assert steps <= env.spec.max_exec_steps
    obs, _ = env.reset()
    assert obs["stage"] == SKELETON and len(obs["parent"]) == get_spec(name).initial(env.spec.space).num_nodes


def test_fixed_design_starts_in_execution_and_checks_action_size():
    spec = get_spec("swimmer")
    d = spec.initial(spec.space)
    env = DesignEnv("swimmer", fixed_design=d.to_dict(), max_exec_steps=5)
    obs, _ = env.reset(seed=0)
    assert obs["stage"] == EXECUTION
    with pytest.raises(ValueError):
        env.step(np.zeros(env.num_controls + 1))
    for _ in range(4):
        *_, trunc, _ = env.step(np.zeros(env.num_controls))
        assert not trunc
    *_, term, trunc, _ = env.step(np.zeros(env.num_controls))
    assert trunc and not term


def test_registry_errors():
    with pytest.raises(ConfigError, match="valid"):
        get_spec("walker")
    with pytest.raises(ConfigError):
        DesignEnv("locomotion-2d", skeleton_steps=-1)
