"""Policies PPO can train: the :class:`Policy` protocol and the Gaussian MLP actor-critic.

PPO (``anima.rl.ppo``) and the rollout workers (``anima.rl.rollout``) only talk to a policy through
:class:`Policy`: sample actions for a batch of observations, re-score stored (observation, action) pairs,
predict values, and fold observations into its normaliser. Anything satisfying it plugs in, including a
graph network over variable-size bodies (Transform2Act), whose observations are not one flat tensor:

- ``structured = False`` (the MLP): observations and actions are arrays batched along dim 0 (or dicts of such
  arrays); storage stacks them into ``[T, N, ...]`` arrays and minibatches index dim 0.
- ``structured = True``: every observation / action is an opaque per-sample item (a graph, a dict of
  variable-size arrays, ...). Rollouts and PPO keep them in plain Python lists and hand a *list* of items to
  ``act`` / ``evaluate`` / ``value``; the policy batches them itself (e.g. concatenating node arrays and
  building a node-to-graph index for a scatter-sum of per-node log-probs).

All returned tensors are float32 of shape ``[B]`` (one log-prob / entropy / value per sample, i.e. summed
over action dimensions or graph nodes).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch
from torch import nn

from anima.rl.normalize import ObsNormalizer

LOG_2PI = float(np.log(2.0 * np.pi))
ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "silu": nn.SiLU}


@runtime_checkable
class Policy(Protocol):
    """What PPO and the rollout workers need from a policy (an ``nn.Module`` in practice)."""

    structured: bool

    def act(
        self, obs: Any, generator: torch.Generator | None = None, deterministic: bool = False
    ) -> tuple[Any, Any]:
        """Sample actions for a batch: ``(actions, log_prob[B])``, float32; no gradients.

        Flat policies return ``actions`` ``[B, A]`` of the observations' kind: numpy arrays for numpy
        observations, tensors on the observations' device for tensors (the device path: nothing comes to
        the host); structured ones a list of B items and numpy log-probs.
        ``deterministic`` returns the mode (the mean for a Gaussian). ``generator`` makes sampling
        reproducible independently of the global torch RNG.
        """
        ...

    def evaluate(self, obs: Any, actions: Any) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Re-score stored actions: ``(log_prob[B], entropy[B], value[B])`` with gradients."""
        ...

    def value(self, obs: Any) -> torch.Tensor:
        """State values ``[B]`` (no normaliser update)."""
        ...

    def update_normalizer(self, obs: Any) -> None:
        """Fold a batch of raw observations into the running statistics (no-op without a normaliser)."""
        ...

    def policy_parameters(self) -> Iterable[nn.Parameter]:
        """Parameters of the actor (optimised at the policy learning rate)."""
        ...

    def value_parameters(self) -> Iterable[nn.Parameter]:
        """Parameters of the critic (optimised at the value learning rate)."""
        ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> Any: ...


def mlp(sizes: Sequence[int], activation: str = "relu", out_gain: float = 1.0) -> nn.Sequential:
    """Linear layers ``sizes[0] -> ... -> sizes[-1]`` with ``activation`` between them (not after the last).

    Hidden layers use orthogonal init with gain sqrt(2) and zero bias; the output layer uses gain ``out_gain``
    (0.01 for a policy mean so that the initial action is ~0, 1.0 for a value head).
    """
    if activation not in ACTIVATIONS:
        raise ValueError(f"unknown activation {activation!r}; valid: {sorted(ACTIVATIONS)}")
    layers: list[nn.Module] = []
    for i, (n_in, n_out) in enumerate(itertools.pairwise(sizes)):
        lin = nn.Linear(n_in, n_out)
        last = i == len(sizes) - 2
        nn.init.orthogonal_(lin.weight, gain=out_gain if last else float(np.sqrt(2.0)))
        nn.init.zeros_(lin.bias)
        layers.append(lin)
        if not last:
            layers.append(ACTIVATIONS[activation]())
    return nn.Sequential(*layers)


def gaussian_log_prob(mean: torch.Tensor, log_std: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """Log-density of a diagonal Gaussian, summed over the last dim: ``[B, A] -> [B]``."""
    z = (action - mean) * torch.exp(-log_std)
    return (-0.5 * z.pow(2) - log_std - 0.5 * LOG_2PI).sum(-1)


def gaussian_entropy(log_std: torch.Tensor, batch: int) -> torch.Tensor:
    """Entropy of a diagonal Gaussian ``[A]`` log-std, summed over dims, repeated to ``[batch]``."""
    return (0.5 + 0.5 * LOG_2PI + log_std).sum(-1).expand(batch)


class GaussianMLPPolicy(nn.Module):
    """Actor-critic: ``pi(a|s) = N(mu(s), diag(exp(log_std))^2)`` and ``V(s)``, both MLPs on normalised obs.

    - The log-std is a fixed buffer (default -2.3, std ~0.1) unless ``learn_log_std``.
    - The mean head's last layer starts near zero (``out_gain`` 0.01 by default), so a fresh policy outputs
      ~0: with residual control (target = reference pose + action) it starts by tracking the reference.
    - ``obs_clip`` is the normaliser's clip in standard deviations; ``normalize_obs=False`` disables it.
    - Observations: float32 ``[B, obs_dim]`` (numpy or torch); actions ``[B, act_dim]``.
    - Device: the module runs where its parameters are (``policy.to(device)``); numpy observations go
      there and their actions come back as numpy, tensors stay on their device.
    """

    structured = False

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: Sequence[int] = (512, 256),
        value_hidden: Sequence[int] = (512, 256),
        activation: str = "relu",
        log_std: float = -2.3,
        learn_log_std: bool = False,
        out_gain: float = 0.01,
        normalize_obs: bool = True,
        obs_clip: float = 5.0,
    ):
        super().__init__()
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.normalizer = ObsNormalizer(self.obs_dim, clip=obs_clip, enabled=normalize_obs)
        self.actor = mlp([self.obs_dim, *hidden, self.act_dim], activation, out_gain=out_gain)
        self.critic = mlp([self.obs_dim, *value_hidden, 1], activation, out_gain=1.0)
        init = torch.full((self.act_dim,), float(log_std))
        if learn_log_std:
            self.log_std = nn.Parameter(init)
        else:
            self.register_buffer("log_std", init)

    # -- helpers -------------------------------------------------------------------------------------------
    def _tensor(self, x: Any) -> torch.Tensor:
        """``x`` as float32 on the parameters' device."""
        if not isinstance(x, torch.Tensor):
            x = torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))
        return x.to(self.log_std.device, torch.float32)

    def mean_action(self, obs: Any) -> torch.Tensor:
        """The Gaussian mean ``[B, A]`` (the test-time action)."""
        return self.actor(self.normalizer(self._tensor(obs)))

    # -- CleanRL-style pair ----------------------------------------------------------------------------
    def get_value(self, obs: Any) -> torch.Tensor:
        """``V(s)`` as ``[B]``."""
        return self.critic(self.normalizer(self._tensor(obs))).squeeze(-1)

    def get_action_and_value(
        self, obs: Any, action: torch.Tensor | None = None, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(action[B,A], log_prob[B], entropy[B], value[B])``; samples an action unless one is given."""
        x = self.normalizer(self._tensor(obs))
        mean = self.actor(x)
        log_std = self.log_std.expand_as(mean)
        if action is None:
            noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
            action = mean + noise * torch.exp(log_std)
        else:
            action = self._tensor(action)
        logp = gaussian_log_prob(mean, log_std, action)
        ent = gaussian_entropy(self.log_std, mean.shape[0])
        return action, logp, ent, self.critic(x).squeeze(-1)

    # -- Policy protocol ---------------------------------------------------------------------------------
    @torch.no_grad()
    def act(
        self, obs: Any, generator: torch.Generator | None = None, deterministic: bool = False
    ) -> tuple[np.ndarray, np.ndarray] | tuple[torch.Tensor, torch.Tensor]:
        mean = self.mean_action(obs)
        if deterministic:
            action = mean
        else:  # ``generator`` lives on the parameters' device (torch draws the noise there)
            noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
            action = mean + noise * torch.exp(self.log_std)
        logp = gaussian_log_prob(mean, self.log_std.expand_as(mean), action)
        if isinstance(obs, torch.Tensor):
            return action, logp
        return action.cpu().numpy(), logp.cpu().numpy()

    def evaluate(self, obs: Any, actions: Any) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        _, logp, ent, value = self.get_action_and_value(obs, self._tensor(actions))
        return logp, ent, value

    def value(self, obs: Any) -> torch.Tensor:
        return self.get_value(obs)

    def update_normalizer(self, obs: Any) -> None:
        self.normalizer.update(obs)

    def policy_parameters(self) -> list[nn.Parameter]:
        params = list(self.actor.parameters())
        if isinstance(self.log_std, nn.Parameter):
            params.append(self.log_std)
        return params

    def value_parameters(self) -> list[nn.Parameter]:
        return list(self.critic.parameters())
