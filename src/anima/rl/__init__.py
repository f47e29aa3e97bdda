"""Shared reinforcement learning: PPO, policies, rollouts and observation normalisation.

Plugging an env into PPO::

    from functools import partial
    from anima.rl import PPOConfig, train

    env_fn = partial(MyEnv, clip="walk")           # picklable: a top-level class/function or a partial
    cfg = PPOConfig(iterations=500, steps_per_iteration=8192, minibatch_size=512, epochs=5)
    result = train(cfg, env_fn, run_dir="runs/walk", resume=True,
                   progress_fn=lambda it, m: print(it, m.get("charts/episode_return")))
    result.policy.act(obs[None], deterministic=True)  # test time: the mean action

Env contract (gymnasium): ``reset(seed=) -> (obs, info)``, ``step(a) -> (obs, reward, terminated,
truncated, info)``, ``observation_space.shape`` / ``action_space.shape`` (read once to size the default
policy), float observations. ``info["reward/<term>"]`` scalars are averaged per episode and logged;
``info["sim_unstable"] = True`` ends the episode (counted as ``charts/sim_unstable``); NaN/inf observations or
rewards end it too (``charts/nan_guard``). Actions are clipped to finite Box bounds (``clip_actions``).
Time limits must be reported as ``truncated`` (PPO bootstraps from the final observation's value).

Modules (each readable on its own):

- ``ppo``: :class:`PPOConfig` (frozen; ``anima.config.add_config_flags`` makes it flags/YAML),
  ``compute_gae(rewards, values, next_values, terminated, truncated, gamma, lam)`` (all ``[T, N]``),
  ``ppo_loss(new_logp, old_logp, adv, values, returns, entropy, clip, ...) -> (loss, stats)``,
  ``ppo_update(policy, optimizer, batch, cfg, generator)``, :class:`PPOTrainer` (``iterate()``, ``train()``,
  ``save()``, ``checkpoint_payload()``; ``state`` = iteration / env_steps / elapsed_s),
  ``train(cfg, env_fn, policy=None, run_dir=None, resume=False, progress_fn=None, extra_state=None)
  -> TrainResult(policy, state, history, run_dir)``, ``load_policy(checkpoint) -> GaussianMLPPolicy``.
  ``run_dir`` gets ``checkpoint.pt`` (atomic, checksummed; every ``checkpoint_every`` iterations and at the
  end), ``progress.csv``, ``config.yaml`` and ``tb/``. Metric names: ``charts/episode_return``,
  ``charts/episode_length``, ``charts/episodes``, ``charts/sim_unstable``, ``charts/nan_guard``,
  ``reward/<term>``, ``losses/{policy_loss,value_loss,entropy,approx_kl,clip_frac,explained_variance}``,
  ``perf/{steps_per_s,rollout_steps_per_s,update_samples_per_s,rollout_s,update_s}``, ``env_steps``,
  ``time_s``.
- ``policies``: the :class:`Policy` protocol PPO and the workers rely on (``act``, ``evaluate``, ``value``,
  ``update_normalizer``, ``policy_parameters``, ``value_parameters``, ``state_dict``, ``structured``) and
  :class:`GaussianMLPPolicy(obs_dim, act_dim, hidden=(512, 256), value_hidden=(512, 256),
  activation="relu", log_std=-2.3, learn_log_std=False, out_gain=0.01, normalize_obs=True, obs_clip=5.0)`
  with the CleanRL pair ``get_value(obs)`` / ``get_action_and_value(obs, action=None)`` and
  ``mean_action(obs)``. Its normaliser lives inside it, so weights and statistics travel together.
- ``rollout``: :class:`SerialSampler`, :class:`ParallelSampler` (one process per core, own env + policy
  copy, one state_dict broadcast per iteration), :class:`EnvRunner`, :class:`Rollout`, ``take``.
- ``normalize``: :class:`RunningMeanStd` (float64, mergeable) and :class:`ObsNormalizer` (torch module).
- ``evaluate``: ``evaluate_policy(policy, env_fn, episodes, seed, deterministic=True)``.
- ``logger``: :class:`ScalarLogger` (CSV + TensorBoard, resume-aware).

Batched envs: ``env_fn = BatchedEnvFn(factory)`` where ``factory(num_envs)`` builds one object that
simulates ``num_envs`` worlds and computes their observations and rewards with array operations
(``reset_one(i, seed)``, ``step_batch(actions[N])``; see :class:`anima.rl.rollout.BatchedEnvFn`). Each
worker then holds one such batch of ``envs_per_worker`` worlds, which keeps the env's Python cost per world
small against physics (``anima.sim.imitation.ImitationVecEnv`` is one). Plain gymnasium envs are wrapped in
``EnvList`` and need nothing.

Structured observations (a GNN over variable-size bodies, Transform2Act): write a policy module with
``structured = True``. Envs may then return any per-sample object (e.g. a dict of node features and edges)
and take any per-sample action (e.g. one value per node). Rollouts and PPO store these as Python lists and
pass *lists* of samples to ``act`` / ``evaluate`` / ``value``; the policy batches them itself (concatenate
node arrays, build an edge index and a node-to-graph index, sum per-node log-probs per graph) and returns
``[B]`` tensors. It provides ``update_normalizer(list_of_obs)`` for its own node-feature normaliser (or a
no-op) and splits its parameters into policy and value groups. Nothing else in PPO changes.

Threads: rollout workers use 1 torch thread each; the update uses ``cfg.torch_threads`` (0 = torch's
default, all cores). On a machine whose cores are shared with other jobs, set it to 1: with oversubscribed
cores an OpenMP pool is many times slower.
"""

from anima.rl.evaluate import evaluate_policy
from anima.rl.normalize import ObsNormalizer, RunningMeanStd
from anima.rl.policies import GaussianMLPPolicy, Policy
from anima.rl.ppo import PPOConfig, PPOTrainer, TrainResult, compute_gae, load_policy, ppo_loss, train
from anima.rl.rollout import ParallelSampler, Rollout, SerialSampler

__all__ = [
    "GaussianMLPPolicy",
    "ObsNormalizer",
    "PPOConfig",
    "PPOTrainer",
    "ParallelSampler",
    "Policy",
    "Rollout",
    "RunningMeanStd",
    "SerialSampler",
    "TrainResult",
    "compute_gae",
    "evaluate_policy",
    "load_policy",
    "ppo_loss",
    "train",
]
