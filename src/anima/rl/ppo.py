"""Proximal Policy Optimisation (clipped surrogate), readable top to bottom.

Order: the config, the pure maths (GAE, the loss), one training iteration, the trainer over an explicit state
(checkpoint / resume / logging), and ``train``. Defaults follow the thesis code for RFC motion imitation
(gamma 0.95, lambda 0.95, clip 0.2, Adam 5e-5 policy / 3e-4 value, minibatch 2048, 10 epochs).

One iteration:
1. broadcast the policy (weights + normaliser statistics) and collect ``steps_per_iteration`` env steps
   (``anima.rl.rollout``); observations are stored raw;
2. fold the new observations into the running normaliser (so sampling in the next iteration and this
   iteration's update see the same statistics), then compute values of all stored observations, of the
   observation after the last step and of the final observations of truncated episodes;
3. GAE (bootstrapping from the final observation on truncation, not on termination);
4. ``epochs`` passes over shuffled minibatches, one Adam optimiser with a policy and a value parameter group,
   gradients clipped per group;
5. log, call ``progress_fn``, checkpoint every ``checkpoint_every`` iterations.

The behaviour log-probabilities are recomputed under the updated normaliser before the first gradient step
(the workers sampled under the previous statistics; their log-probs would make ratio = 1 false for many
samples before the policy has changed at all). Values are recomputed likewise.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import random
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from anima.checkpoint import load_checkpoint, save_checkpoint
from anima.config import config_to_dict, option
from anima.errors import CheckpointError, ConfigError
from anima.rl.logger import ScalarLogger
from anima.rl.policies import GaussianMLPPolicy, Policy
from anima.rl.rollout import (
    ParallelSampler,
    Rollout,
    SerialSampler,
    default_num_workers,
    make_envs,
    take,
    tree_reshape_tn,
)

CHECKPOINT_FORMAT = "anima.rl.ppo/1"



# ---------------------------------------------------------------------------------------------------------
# Config
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PPOConfig:
    """Every PPO hyperparameter. Defaults: the thesis code's RFC imitation settings."""

    # run length
    iterations: int = option(100, "PPO iterations to run (total, counting resumed ones)")
    minutes: float = option(0.0, "wall-clock budget in minutes, summed over resumes (0 = no limit)")
    seed: int = option(0, "seed for network init, sampling noise, env resets and minibatch order")
    # sampling
    steps_per_iteration: int = option(50_000, "env steps collected per iteration, over all envs")
    num_workers: int = option(0, "rollout worker processes (0 = one per core; 1 = in this process)")
    envs_per_worker: int = option(1, "envs stepped together by each worker")
    start_method: str = option("fork", "worker start method: fork (fast start), spawn or forkserver")
    backend: str = option("process", "rollout workers: process (on this machine) or ray (Ray actors)")
    address: str = option("", "Ray cluster address for --backend ray (empty: start a local Ray instance)")
    reset_every_iteration: bool = option(True, "reset envs at each iteration start (exact resume; episodes cut)")
    clip_actions: bool = option(True, "clip actions to the env's finite Box bounds before stepping")
    # returns
    gamma: float = option(0.95, "discount factor")
    gae_lambda: float = option(0.95, "GAE lambda")
    # update
    epochs: int = option(10, "optimisation passes over each batch")
    minibatch_size: int = option(2048, "samples per gradient step")
    policy_lr: float = option(5e-5, "Adam learning rate of the policy (actor)")
    value_lr: float = option(3e-4, "Adam learning rate of the value function (critic)")
    clip: float = option(0.2, "PPO ratio clip epsilon")
    value_clip: float = option(0.0, "clip value predictions to old +- this (0 = no value clipping)")
    vf_coef: float = option(1.0, "value loss weight (own param group, so mostly a gradient-clip scale)")
    ent_coef: float = option(0.0, "entropy bonus weight (a fixed log-std has no entropy gradient)")
    max_grad_norm: float = option(0.5, "gradient-norm clip applied per group (policy, value); 0 = off")
    norm_adv: bool = option(True, "standardise advantages over the batch")
    target_kl: float = option(0.0, "stop the epoch loop once approx-KL exceeds this (0 = never)")
    # default policy (GaussianMLPPolicy), used when no policy is passed in
    hidden: tuple[int, ...] = option((512, 256), "policy MLP hidden sizes")
    value_hidden: tuple[int, ...] = option((512, 256), "value MLP hidden sizes")
    activation: str = option("relu", "MLP activation: relu, tanh, elu or silu")
    log_std: float = option(-2.3, "initial (fixed unless learn_log_std) log standard deviation of actions")
    learn_log_std: bool = option(False, "make log-std a learned parameter")
    normalize_obs: bool = option(True, "running mean/std observation normalisation")
    obs_clip: float = option(5.0, "clip normalised observations to +- this many standard deviations")
    # compute, logging and checkpoints
    torch_threads: int = option(0, "torch threads for the update (0 = torch default, i.e. all cores)")
    update_precision: str = option("float32", "matmuls of the update: float32, or bfloat16 (CPU autocast: ~2x "
                                   "faster where the CPU has AMX / AVX512-BF16; old log-probs recomputed alike)")
    checkpoint_every: int = option(10, "save a checkpoint every N iterations (and always at the end)")
    tensorboard: bool = option(True, "also write TensorBoard events (CSV is always written)")

    def __post_init__(self) -> None:
        checks = [
            (self.iterations >= 0, "iterations must be >= 0"),
            (self.minutes >= 0, "minutes must be >= 0"),
            (self.steps_per_iteration > 0, "steps_per_iteration must be > 0"),
            (self.num_workers >= 0, "num_workers must be >= 0"),
            (self.envs_per_worker > 0, "envs_per_worker must be > 0"),
            (self.start_method in ("spawn", "fork", "forkserver"), "start_method: spawn, fork or forkserver"),
            (self.backend in ("process", "ray"), "backend: process or ray"),
            (self.update_precision in UPDATE_PRECISIONS, f"update_precision: one of {UPDATE_PRECISIONS}"),
            (0.0 <= self.gamma <= 1.0, "gamma must be in [0, 1]"),
            (0.0 <= self.gae_lambda <= 1.0, "gae_lambda must be in [0, 1]"),
            (self.epochs > 0, "epochs must be > 0"),
            (self.minibatch_size > 0, "minibatch_size must be > 0"),
            (self.policy_lr >= 0 and self.value_lr >= 0, "learning rates must be >= 0"),
            (self.clip > 0, "clip must be > 0"),
            (self.activation in ("relu", "tanh", "elu", "silu"), "activation: relu, tanh, elu or silu"),
            (self.checkpoint_every > 0, "checkpoint_every must be > 0"),
            (len(self.hidden) > 0 and len(self.value_hidden) > 0, "hidden sizes must be non-empty"),
        ]
        bad = [msg for ok, msg in checks if not ok]
        if bad:
            raise ConfigError("PPOConfig: " + "; ".join(bad))

    # filled at runtime ---------------------------------------------------------------------------------
    @property
    def workers(self) -> int:
        """Worker processes actually used (``num_workers`` with 0 resolved to the core count)."""
        return self.num_workers or default_num_workers()

    @property
    def num_envs(self) -> int:
        return self.workers * self.envs_per_worker

    @property
    def horizon(self) -> int:
        """Steps per env per iteration (``steps_per_iteration`` rounded up to a multiple of ``num_envs``);
        with ``backend='ray'`` and ``num_workers=0`` the trainer counts the cluster's CPUs instead."""
        return math.ceil(self.steps_per_iteration / self.num_envs)


# fields that may differ between a checkpoint and the config that resumes it
RESUMABLE_CHANGES = (  # fields a --resume may change; learning rates apply from the resumed iteration on
    "iterations",
    "policy_lr",
    "value_lr",
    "minutes",
    "num_workers",
    "start_method",
    "backend",
    "address",
    "torch_threads",
    "update_precision",
    "checkpoint_every",
    "tensorboard",
)


# ---------------------------------------------------------------------------------------------------------
# Pure maths
# ---------------------------------------------------------------------------------------------------------
def compute_gae(
    rewards: np.ndarray,
    values: np.ndarray,
    next_values: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
    gamma: float,
    lam: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimates and value targets.

    All inputs are ``[T, N]`` (time, env). ``values[t] = V(s_t)``; ``next_values[t] = V(s_{t+1})`` where
    ``s_{t+1}`` is the true successor of step t: the next stored observation, or, when the episode ended at
    t, the *final* observation (needed on truncation; ignored on termination). ``terminated[t]``: the episode
    ended in a terminal state (no bootstrap). ``truncated[t]``: it was cut (time limit, iteration end):
    bootstrap from ``next_values[t]``. Either one stops the advantage recursion at t.

    ``delta_t = r_t + gamma * (1 - terminated_t) * next_values_t - values_t``
    ``A_t = delta_t + gamma * lam * (1 - done_t) * A_{t+1}``, ``done = terminated | truncated``.

    Returns ``(advantages, returns = advantages + values)``, float32 ``[T, N]``.
    """
    rewards = np.asarray(rewards, np.float64)
    values = np.asarray(values, np.float64)
    next_values = np.asarray(next_values, np.float64)
    term = np.asarray(terminated, bool)
    done = term | np.asarray(truncated, bool)
    delta = rewards + gamma * np.where(term, 0.0, next_values) - values
    carry = np.where(done, 0.0, gamma * lam)
    adv = np.zeros_like(rewards)
    last = np.zeros(rewards.shape[1:], np.float64)
    for t in range(rewards.shape[0] - 1, -1, -1):
        last = delta[t] + carry[t] * last
        adv[t] = last
    return adv.astype(np.float32), (adv + values).astype(np.float32)


def ppo_loss(
    new_log_prob: torch.Tensor,
    old_log_prob: torch.Tensor,
    advantages: torch.Tensor,
    new_values: torch.Tensor,
    returns: torch.Tensor,
    entropy: torch.Tensor,
    clip: float,
    vf_coef: float = 1.0,
    ent_coef: float = 0.0,
    old_values: torch.Tensor | None = None,
    value_clip: float = 0.0,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """The PPO objective for one minibatch; every tensor is ``[B]``.

    ``ratio = exp(new_log_prob - old_log_prob)``
    ``L_pi = -mean(min(ratio * A, clip(ratio, 1 - clip, 1 + clip) * A))``
    ``L_v = 0.5 * mean((V - R)^2)`` (with ``value_clip > 0``: the max of that and the clipped prediction's)
    ``loss = L_pi + vf_coef * L_v - ent_coef * mean(entropy)``

    Returns ``(loss, stats)``; stats are detached scalars: policy_loss, value_loss, entropy, approx_kl
    (``mean((ratio - 1) - log ratio)``, Schulman's low-variance estimator) and clip_frac.
    """
    log_ratio = new_log_prob - old_log_prob
    ratio = torch.exp(log_ratio)
    pg1 = ratio * advantages
    pg2 = torch.clamp(ratio, 1.0 - clip, 1.0 + clip) * advantages
    policy_loss = -torch.min(pg1, pg2).mean()
    v_err = (new_values - returns).pow(2)
    if value_clip > 0 and old_values is not None:
        v_clipped = old_values + torch.clamp(new_values - old_values, -value_clip, value_clip)
        v_err = torch.max(v_err, (v_clipped - returns).pow(2))
    value_loss = 0.5 * v_err.mean()
    ent = entropy.mean()
    loss = policy_loss + vf_coef * value_loss - ent_coef * ent
    with torch.no_grad():
        stats = {
            "policy_loss": policy_loss.detach(),
            "value_loss": value_loss.detach(),
            "entropy": ent.detach(),
            "approx_kl": ((ratio - 1.0) - log_ratio).mean(),
            "clip_frac": ((ratio - 1.0).abs() > clip).float().mean(),
        }
    return loss, stats


def explained_variance(pred: np.ndarray, target: np.ndarray) -> float:
    """``1 - Var(target - pred) / Var(target)`` (nan when the target is constant)."""
    var = float(np.var(target))
    return float("nan") if var == 0 else 1.0 - float(np.var(target - pred)) / var


# ---------------------------------------------------------------------------------------------------------
# Batch preparation and the update
# ---------------------------------------------------------------------------------------------------------
def _flatten(data: Any, structured: bool) -> Any:
    """``[T, N, ...]`` storage to ``[T*N, ...]`` (torch tensors for flat policies, a list for structured)."""
    if structured:
        return [x for row in data for x in row]
    return _to_torch(tree_reshape_tn(data))


def _to_torch(tree: Any) -> Any:
    """Tensors of a tree of arrays; tensors (a device-path rollout's, on its device) stay as they are."""
    if isinstance(tree, dict):
        return {k: _to_torch(v) for k, v in tree.items()}
    if isinstance(tree, torch.Tensor):
        return tree
    return torch.from_numpy(np.ascontiguousarray(tree))


def _count(data: Any) -> int:
    if isinstance(data, dict):
        return _count(next(iter(data.values())))
    return len(data)


@torch.no_grad()
def batched_value(policy: Policy, obs: Any, chunk: int = 8192) -> np.ndarray:
    """``policy.value`` over a batch in chunks: float32 ``[B]``."""
    n = _count(obs)
    if n == 0:
        return np.zeros(0, np.float32)
    structured = bool(getattr(policy, "structured", False))
    if not structured and not isinstance(obs, torch.Tensor | dict):
        obs = _to_torch(obs)
    out = [policy.value(take(obs, slice(s, s + chunk))).float().cpu().numpy() for s in range(0, n, chunk)]
    return np.concatenate(out)


@torch.no_grad()
def batched_log_prob(policy: Policy, obs: Any, actions: Any, chunk: int = 8192) -> torch.Tensor:
    """``policy.evaluate``'s log-probabilities of ``actions`` over a batch in chunks: float32 ``[B]``."""
    n = _count(obs)
    out = [policy.evaluate(take(obs, slice(s, s + chunk)), take(actions, slice(s, s + chunk)))[0].float()
           for s in range(0, n, chunk)]
    return torch.cat(out) if out else torch.zeros(0)


@dataclass
class Batch:
    """One iteration's training data, flattened to ``B = T * N`` samples (time-major)."""

    obs: Any
    actions: Any
    log_probs: torch.Tensor
    advantages: torch.Tensor
    returns: torch.Tensor
    values: torch.Tensor

    @property
    def size(self) -> int:
        return int(self.log_probs.shape[0])


UPDATE_PRECISIONS = ("float32", "bfloat16")


def update_autocast(cfg: PPOConfig, device: torch.device | None = None) -> torch.autocast:
    """The matmul precision of the update's forward passes on ``device`` (default the CPU; the rollout's
    policy always runs in float32).

    With bfloat16 the old log-probs are recomputed under the same autocast, so the PPO ratio starts at
    exactly 1 and only the parameter change moves it; values for GAE stay float32."""
    return torch.autocast(device.type if device is not None else "cpu", dtype=torch.bfloat16,
                          enabled=cfg.update_precision == "bfloat16")


def prepare_batch(policy: Policy, ro: Rollout, cfg: PPOConfig) -> tuple[Batch, dict[str, float]]:
    """Values (recomputed under the current normaliser), GAE and flattening of one rollout."""
    structured = bool(getattr(policy, "structured", False))
    t_len, n = ro.rewards.shape
    obs = _flatten(ro.obs, structured)
    values = batched_value(policy, obs).reshape(t_len, n)
    next_values = np.empty_like(values)
    next_values[:-1] = values[1:]
    next_values[-1] = batched_value(policy, ro.last_obs if structured else _to_torch(ro.last_obs))
    if ro.final_index.shape[0]:
        final = batched_value(policy, ro.final_obs if structured else _to_torch(ro.final_obs))
        next_values[ro.final_index[:, 0], ro.final_index[:, 1]] = final
    adv, ret = compute_gae(
        ro.rewards, values, next_values, ro.terminated, ro.truncated, cfg.gamma, cfg.gae_lambda
    )
    actions = _flatten(ro.actions, structured)
    with update_autocast(cfg, policy_device(policy)):
        log_probs = batched_log_prob(policy, obs, actions)
    # GAE ran on the host; its results go where the observations are (a device-path rollout's device)
    on_device = functools.partial(torch.as_tensor, device=log_probs.device)
    sampled_log_probs = on_device(ro.log_probs.reshape(-1))
    batch = Batch(
        obs=obs,
        actions=actions,
        log_probs=log_probs,
        advantages=on_device(adv.reshape(-1)),
        returns=on_device(ret.reshape(-1)),
        values=on_device(values.reshape(-1).astype(np.float32)),
    )
    stats = {
        "losses/explained_variance": explained_variance(values.reshape(-1), ret.reshape(-1)),
        "charts/value_mean": float(values.mean()),
        # how far the normaliser update moved the behaviour log-probs (the samples it would have mis-clipped)
        "charts/logp_shift_clipped_frac": float(((log_probs - sampled_log_probs).exp() - 1).abs().gt(0.2).float()
                                                .mean()) if log_probs.numel() else 0.0,
    }
    return batch, stats


def policy_device(policy: Policy) -> torch.device:
    """Where a policy's parameters are (the CPU for one without any)."""
    param = next(iter(policy.policy_parameters()), None)
    return param.device if param is not None else torch.device("cpu")


def make_optimizer(policy: Policy, cfg: PPOConfig) -> torch.optim.Adam:
    """One Adam, two parameter groups: ``policy`` at ``policy_lr`` and ``value`` at ``value_lr``."""
    return torch.optim.Adam(
        [
            {"params": list(policy.policy_parameters()), "lr": cfg.policy_lr, "name": "policy"},
            {"params": list(policy.value_parameters()), "lr": cfg.value_lr, "name": "value"},
        ],
        eps=1e-5,
    )


def ppo_update(
    policy: Policy, optimizer: torch.optim.Optimizer, batch: Batch, cfg: PPOConfig, generator: torch.Generator
) -> dict[str, float]:
    """``cfg.epochs`` passes of minibatch SGD on ``batch``; returns mean loss statistics."""
    adv = batch.advantages
    if cfg.norm_adv and batch.size > 1:
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    n_mb = max(1, round(batch.size / cfg.minibatch_size))
    sums: dict[str, float] = {}
    steps, stopped = 0, False
    device = policy_device(policy)
    for _ in range(cfg.epochs):
        perm = torch.randperm(batch.size, generator=generator).to(device)
        for idx in torch.tensor_split(perm, n_mb):
            with update_autocast(cfg, device):
                new_logp, entropy, new_v = policy.evaluate(take(batch.obs, idx), take(batch.actions, idx))
                loss, stats = ppo_loss(
                    new_logp.float(),
                    batch.log_probs[idx],
                    adv[idx],
                    new_v.float(),
                    batch.returns[idx],
                    entropy.float(),
                    cfg.clip,
                    cfg.vf_coef,
                    cfg.ent_coef,
                    old_values=batch.values[idx],
                    value_clip=cfg.value_clip,
                )
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.max_grad_norm > 0:
                for group in optimizer.param_groups:
                    norm = torch.nn.utils.clip_grad_norm_(group["params"], cfg.max_grad_norm)
                    key = f"losses/grad_norm_{group.get('name', 'group')}"
                    sums[key] = sums.get(key, 0.0) + float(norm)
            optimizer.step()
            for k, v in stats.items():
                sums[f"losses/{k}"] = sums.get(f"losses/{k}", 0.0) + float(v)
            steps += 1
        if cfg.target_kl > 0 and sums["losses/approx_kl"] / steps > cfg.target_kl:
            stopped = True
            break
    out = {k: v / steps for k, v in sums.items()}
    out["losses/minibatch_steps"] = float(steps)
    out["losses/early_stop"] = float(stopped)
    return out


def episode_metrics(episodes: list[dict[str, float]]) -> dict[str, float]:
    """Per-iteration means of episode records (return, length, reward/<term>) and counts of flags."""
    out: dict[str, float] = {"charts/episodes": float(len(episodes))}
    if not episodes:
        return out
    out["charts/episode_return"] = float(np.mean([e["return"] for e in episodes]))
    out["charts/episode_length"] = float(np.mean([e["length"] for e in episodes]))
    out["charts/sim_unstable"] = float(sum(e.get("sim_unstable", 0.0) for e in episodes))
    out["charts/nan_guard"] = float(sum(e.get("nan_guard", 0.0) for e in episodes))
    keys = sorted({k for e in episodes for k in e} - {"return", "length", "sim_unstable", "nan_guard"})
    for k in keys:
        vals = [e[k] for e in episodes if k in e]
        out[k] = float(np.mean(vals))
    return out


# ---------------------------------------------------------------------------------------------------------
# The trainer: explicit state, checkpoint / resume, logging
# ---------------------------------------------------------------------------------------------------------
def build_default_policy(cfg: PPOConfig, obs_dim: int, act_dim: int) -> GaussianMLPPolicy:
    return GaussianMLPPolicy(obs_dim, act_dim, **default_policy_kwargs(cfg))


def default_policy_kwargs(cfg: PPOConfig) -> dict[str, Any]:
    return {
        "hidden": tuple(cfg.hidden),
        "value_hidden": tuple(cfg.value_hidden),
        "activation": cfg.activation,
        "log_std": cfg.log_std,
        "learn_log_std": cfg.learn_log_std,
        "normalize_obs": cfg.normalize_obs,
        "obs_clip": cfg.obs_clip,
    }


def _space_dims(env_fn: Callable[[], Any]) -> tuple[int, int]:
    env = make_envs(env_fn, 1)
    try:
        obs_dim = int(np.prod(env.observation_space.shape))
        act_dim = int(np.prod(env.action_space.shape))
    finally:
        if hasattr(env, "close"):
            env.close()
    return obs_dim, act_dim


@dataclass
class TrainState:
    """Everything that changes during training (the policy and optimiser hold their own tensors)."""

    iteration: int = 0
    env_steps: int = 0
    elapsed_s: float = 0.0


ProgressFn = Callable[[int, dict[str, float]], Any]


class PPOTrainer:
    """PPO on ``env_fn`` envs. ``policy`` defaults to a :class:`GaussianMLPPolicy` sized from the env spaces.

    ``run_dir``: where ``checkpoint.pt``, ``progress.csv``, ``config.yaml`` and ``tb/`` go (None: nothing is
    written). ``resume=True`` loads ``run_dir/checkpoint.pt`` if present (policy, normaliser, optimiser,
    iteration count, RNG states) and continues exactly where it stopped. ``progress_fn(iteration, metrics)``
    is called after every iteration; returning ``False`` stops training. ``extra_state`` is stored in and
    restored from every checkpoint (e.g. the caller's own config), see :meth:`checkpoint_payload`.
    """

    def __init__(
        self,
        cfg: PPOConfig,
        env_fn: Callable[[], Any],
        policy: Policy | None = None,
        run_dir: str | Path | None = None,
        resume: bool = False,
        progress_fn: ProgressFn | None = None,
        extra_state: dict[str, Any] | None = None,
    ):
        self.cfg = cfg
        self.env_fn = env_fn
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self.progress_fn = progress_fn
        self.extra_state = dict(extra_state or {})
        self.state = TrainState()
        torch.manual_seed(cfg.seed)
        np.random.seed(cfg.seed % 2**32)
        random.seed(cfg.seed)
        self.policy_kwargs: dict[str, Any] | None = None
        if policy is None:
            obs_dim, act_dim = _space_dims(env_fn)
            self.policy_kwargs = {"obs_dim": obs_dim, "act_dim": act_dim, **default_policy_kwargs(cfg)}
            policy = GaussianMLPPolicy(**self.policy_kwargs)
        self.policy = policy
        # workers first: fork before the TensorBoard writer starts its thread
        self.sampler = self._build_sampler()
        # the device path (an env with device arrays) keeps its rollouts on the env's device: the policy
        # and its optimizer live there too (moved before the optimizer: Adam's restored state follows them)
        self.device = getattr(self.sampler, "device", torch.device("cpu"))
        policy.to(self.device)
        self.optimizer = make_optimizer(policy, cfg)
        ckpt = self.checkpoint_path
        if resume and ckpt is not None and ckpt.is_file():
            try:
                self._restore(load_checkpoint(ckpt))
            except Exception:
                self.sampler.close()
                raise
        self.logger = None
        if self.run_dir is not None:
            from anima.atomic import atomic_write_text

            self.run_dir.mkdir(parents=True, exist_ok=True)
            import yaml

            atomic_write_text(
                self.run_dir / "config.yaml", yaml.safe_dump(config_to_dict(cfg), sort_keys=False)
            )
            self.logger = ScalarLogger(
                self.run_dir,
                resume_step=self.state.iteration if resume else None,
                tensorboard=cfg.tensorboard,
            )
            if self.state.iteration == 0:
                table = "\n".join(f"|{k}|{v}|" for k, v in config_to_dict(cfg).items())
                self.logger.text("hyperparameters", "|param|value|\n|-|-|\n" + table)

    def _build_sampler(self) -> Any:
        """The rollout sampler of ``cfg.backend`` and ``cfg.workers`` (Serial, Parallel or Ray)."""
        cfg, env_fn, policy = self.cfg, self.env_fn, self.policy
        runner_kwargs = {"reset_every_iteration": cfg.reset_every_iteration, "clip_actions": cfg.clip_actions}
        if cfg.backend == "ray":
            from anima.rl.ray_backend import RaySampler

            return RaySampler(env_fn, policy, cfg.num_workers, cfg.envs_per_worker, cfg.seed, cfg.address,
                              **runner_kwargs)
        if cfg.workers <= 1:
            return SerialSampler(env_fn, cfg.envs_per_worker, cfg.seed, **runner_kwargs)
        return ParallelSampler(env_fn, policy, cfg.workers, cfg.envs_per_worker, cfg.seed, cfg.start_method,
                               **runner_kwargs)

    # -- checkpoints -----------------------------------------------------------------------------------
    @property
    def checkpoint_path(self) -> Path | None:
        return self.run_dir / "checkpoint.pt" if self.run_dir is not None else None

    def checkpoint_payload(self) -> dict[str, Any]:
        return {
            "format": CHECKPOINT_FORMAT,
            "config": config_to_dict(self.cfg),
            "state": dataclasses.asdict(self.state),
            "policy": self.policy.state_dict(),
            "policy_kwargs": self.policy_kwargs,
            "optimizer": self.optimizer.state_dict(),
            "rng": {
                "torch": torch.get_rng_state(),
                "numpy": np.random.get_state(),
                "python": random.getstate(),
            },
            "extra": self.extra_state,
        }

    def save(self, path: str | Path | None = None) -> None:
        path = path or self.checkpoint_path
        if path is not None:
            save_checkpoint(path, self.checkpoint_payload())

    def _restore(self, payload: dict[str, Any]) -> None:
        if payload.get("format") != CHECKPOINT_FORMAT:
            raise CheckpointError(f"{self.checkpoint_path}: not a PPO checkpoint ({payload.get('format')!r})")
        saved, now = payload["config"], config_to_dict(self.cfg)
        changed = sorted(k for k in now if k not in RESUMABLE_CHANGES and saved.get(k) != now[k])
        if changed:
            diffs = ", ".join(f"{k}: {saved.get(k)!r} -> {now[k]!r}" for k in changed)
            raise ConfigError(f"cannot resume {self.checkpoint_path} with a different config ({diffs})")
        self.policy.load_state_dict(payload["policy"])
        self.optimizer.load_state_dict(payload["optimizer"])
        self._apply_learning_rates(saved)
        self.state = TrainState(**payload["state"])
        rng = payload["rng"]
        torch.set_rng_state(rng["torch"])
        np.random.set_state(rng["numpy"])
        random.setstate(rng["python"])
        self.extra_state = payload.get("extra", {}) or {}

    def _apply_learning_rates(self, saved: dict[str, Any]) -> None:
        """The config's learning rates over the restored optimizer's (a schedule set by hand on --resume)."""
        for group in self.optimizer.param_groups:
            key = f"{group.get('name')}_lr"
            if key in ("policy_lr", "value_lr"):
                group["lr"] = getattr(self.cfg, key)
                if saved.get(key) != group["lr"]:
                    print(f"resumed with {key} {saved.get(key)} -> {group['lr']}", flush=True)

    # -- one iteration -----------------------------------------------------------------------------------
    def iterate(self) -> dict[str, float]:
        """Collect, update and log one iteration; returns its metrics."""
        cfg, it = self.cfg, self.state.iteration
        t0 = time.perf_counter()
        horizon = math.ceil(cfg.steps_per_iteration / self.sampler.num_envs)  # = cfg.horizon, or Ray's CPUs
        if isinstance(self.sampler, SerialSampler):
            threads = torch.get_num_threads()
            torch.set_num_threads(1)
            try:
                ro = self.sampler.collect(self.policy, it, horizon)
            finally:
                torch.set_num_threads(threads)
        else:
            ro = self.sampler.collect(self.policy, it, horizon)
        t1 = time.perf_counter()
        if cfg.torch_threads > 0:
            torch.set_num_threads(cfg.torch_threads)
        structured = bool(getattr(self.policy, "structured", False))
        self.policy.update_normalizer(_flatten(ro.obs, structured) if structured else tree_reshape_tn(ro.obs))
        batch, batch_stats = prepare_batch(self.policy, ro, cfg)
        gen = torch.Generator().manual_seed(
            int(np.random.SeedSequence([cfg.seed, it, 104729]).generate_state(1)[0])
        )
        upd = ppo_update(self.policy, self.optimizer, batch, cfg, gen)
        t2 = time.perf_counter()
        n_steps = ro.horizon * ro.num_envs
        self.state.iteration += 1
        self.state.env_steps += n_steps
        self.state.elapsed_s += t2 - t0
        metrics = {
            "env_steps": float(self.state.env_steps),
            "time_s": self.state.elapsed_s,
            **episode_metrics(ro.episodes),
            "charts/reward_mean": float(ro.rewards.mean()),
            **batch_stats,
            **upd,
            "perf/steps_per_s": n_steps / (t2 - t0),
            "perf/rollout_steps_per_s": n_steps / max(t1 - t0, 1e-9),
            "perf/update_samples_per_s": batch.size * cfg.epochs / max(t2 - t1, 1e-9),
            "perf/rollout_s": t1 - t0,
            "perf/update_s": t2 - t1,
        }
        if self.logger is not None:
            self.logger.log(self.state.iteration, metrics)
        if self.state.iteration % cfg.checkpoint_every == 0:
            self.save()
        self.state.elapsed_s += time.perf_counter() - t2  # training time is wall-clock: logs and checkpoints too
        return metrics

    def done(self) -> bool:
        if self.state.iteration >= self.cfg.iterations:
            return True
        return self.cfg.minutes > 0 and self.state.elapsed_s >= 60.0 * self.cfg.minutes

    def train(self) -> TrainResult:
        history = []
        try:
            while not self.done():
                metrics = self.iterate()
                history.append(metrics)
                started = time.perf_counter()
                stop = self.progress_fn is not None and self.progress_fn(self.state.iteration, metrics) is False
                self.state.elapsed_s += time.perf_counter() - started  # evaluations count as training time
                if stop:
                    break
            self.save()
        finally:
            self.close()
        return TrainResult(policy=self.policy, state=self.state, history=history, run_dir=self.run_dir)

    def close(self) -> None:
        self.sampler.close()
        if self.logger is not None:
            self.logger.close()


@dataclass
class TrainResult:
    policy: Policy
    state: TrainState
    history: list[dict[str, float]]
    run_dir: Path | None


def train(
    cfg: PPOConfig,
    env_fn: Callable[[], Any],
    policy: Policy | None = None,
    run_dir: str | Path | None = None,
    resume: bool = False,
    progress_fn: ProgressFn | None = None,
    extra_state: dict[str, Any] | None = None,
) -> TrainResult:
    """Train with PPO until ``cfg.iterations`` or ``cfg.minutes``; see :class:`PPOTrainer`."""
    trainer = PPOTrainer(cfg, env_fn, policy, run_dir, resume, progress_fn, extra_state)
    return trainer.train()


def load_policy(path: str | Path) -> GaussianMLPPolicy:
    """Rebuild the default MLP policy (weights and normaliser) from a PPO checkpoint."""
    payload = load_checkpoint(path)
    if payload.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path}: no default-MLP policy in this checkpoint")
    return policy_from_payload(payload, path)


def policy_from_payload(payload: dict, source: str | Path) -> GaussianMLPPolicy:
    """The default MLP policy (weights and normaliser, eval mode) of a PPO checkpoint or a shipped file."""
    if payload.get("policy_kwargs") is None or "policy" not in payload:
        raise CheckpointError(f"{source}: no default-MLP policy in this checkpoint")
    policy = GaussianMLPPolicy(**payload["policy_kwargs"])
    policy.load_state_dict(payload["policy"])
    return policy.eval()
