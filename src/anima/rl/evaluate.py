"""Evaluate a policy with its mean action (the test-time policy) for a number of episodes."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from anima.rl.policies import Policy
from anima.rl.rollout import all_finite, tree_stack


def evaluate_policy(
    policy: Policy,
    env_fn: Callable[[], Any],
    episodes: int = 5,
    seed: int = 0,
    deterministic: bool = True,
    max_steps: int = 100_000,
) -> list[dict[str, float]]:
    """Run ``episodes`` episodes in one env; returns ``[{"return", "length", "nan_guard"}]`` per episode.

    Episode ``k`` is reset with seed ``seed + k``. Actions are clipped to finite Box bounds as in training.
    A NaN/inf observation or reward ends the episode with ``nan_guard = 1``.
    """
    env = env_fn()
    structured = bool(getattr(policy, "structured", False))
    space = getattr(env, "action_space", None)
    low, high = getattr(space, "low", None), getattr(space, "high", None)
    out = []
    try:
        for k in range(episodes):
            obs, _ = env.reset(seed=seed + k)
            ret, length, guard = 0.0, 0, 0.0
            while length < max_steps:
                batch = [obs] if structured else tree_stack([obs])
                action, _ = policy.act(batch, deterministic=deterministic)
                a = action[0]
                if (
                    low is not None
                    and high is not None
                    and np.isfinite(low).all()
                    and np.isfinite(high).all()
                ):
                    a = np.clip(a, low, high)
                obs, r, term, trunc, _ = env.step(a)
                length += 1
                if not (np.isfinite(r) and all_finite(obs)):
                    guard = 1.0
                    break
                ret += float(r)
                if term or trunc:
                    break
            out.append({"return": ret, "length": float(length), "nan_guard": guard})
    finally:
        if hasattr(env, "close"):
            env.close()
    return out
