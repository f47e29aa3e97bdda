"""Rollouts: run a policy in gymnasium-API envs and return batched float32 numpy arrays.

Two samplers with one interface, ``collect(policy, iteration, horizon) -> Rollout``:

- :class:`SerialSampler`: envs and policy in this process (1 worker, tests, debugging).
- :class:`ParallelSampler`: one worker process per core. Each worker builds its own envs (from a picklable
  ``env_fn``: a top-level function or ``functools.partial``) and keeps its own copy of the policy; once per
  iteration the trainer broadcasts the weights *and* normaliser statistics (one ``state_dict``), the
  workers run ``horizon`` steps per env with 1 torch thread each, and send their arrays back.

Envs follow gymnasium: ``reset(seed=) -> (obs, info)``, ``step(a) -> (obs, reward, terminated, truncated,
info)``. The sampler resets finished envs itself (no autoreset wrapper) and keeps the final observation of
each *truncated* episode so PPO can bootstrap from its value.

Determinism: the sampling noise of worker ``w`` in iteration ``k`` comes from a generator seeded with
``(seed, k, w)``; with ``reset_every_iteration`` (default) every env is also reset at the start of each
iteration with a seed derived from ``(seed, k, w, i)``. A rollout is then a pure function of the policy
weights and the iteration number, which makes ``--resume`` continue exactly. The cost: an episode never
spans two iterations (it is cut and bootstrapped, like a time limit), so keep ``horizon`` (steps per env per
iteration) well above the episode length.

NaN guard: when an env returns a NaN/inf observation or reward, or its ``info[unstable_key]`` is true (the
simulation blew up), that episode ends there as *terminated* (no bootstrap; a non-finite reward becomes 0),
the env is reset, and the event is counted (``nan_guard`` / ``sim_unstable`` in the episode records). A
non-finite *action* from the policy is a training failure and raises.

Episode records (``Rollout.episodes``): one dict per finished episode with ``return``, ``length``, the
episode mean of every numeric ``info`` entry whose key starts with one of ``mean_info_prefixes`` (default
``reward/``, e.g. ``reward/pose``), the value at the episode's last step of every key a batched env lists
in its ``episode_info_keys`` (e.g. which clip, whether it failed), and 0/1 flags ``sim_unstable`` and
``nan_guard``.

Device arrays: a batched env with an ``array_device`` (a torch device; e.g. the imitation env with
``physics: warp``) returns torch tensors there and resets itself there (``reset_done(mask, seed)``); the
runner then keeps the whole rollout on that device and brings the per-step scalars to the host once per
iteration, where the episode records are counted exactly as for numpy envs (one process only).

Learner-owned env state: a sampler's ``learner`` (None by default) is an object with ``env_state() ->
state`` and ``observe(episodes)``. Each ``collect`` sends ``env_state()`` to every worker with the policy
state, where the batched env receives it (``set_learner_state(state)``) before the iteration's resets, and
hands the iteration's episode records to ``observe`` afterwards. The learner (e.g. hard-negative sampling
weights) lives in the trainer's process, so it is checkpointed with the policy and resumes exactly.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from anima.rl.policies import Policy

EnvFn = Callable[[], Any]


# ---------------------------------------------------------------------------------------------------------
# Batches of observations/actions: arrays (or dicts of arrays) stacked along new leading axes, or, for
# structured policies, nested Python lists of opaque items.
# ---------------------------------------------------------------------------------------------------------
def tree_stack(items: Sequence[Any]) -> Any:
    """Stack a list of arrays (or of dicts of arrays) along a new axis 0; floats become float32."""
    first = items[0]
    if isinstance(first, dict):
        return {k: tree_stack([x[k] for x in items]) for k in first}
    arr = np.stack([np.asarray(x) for x in items])
    return arr.astype(np.float32, copy=False) if np.issubdtype(arr.dtype, np.floating) else arr


def tree_concat(trees: Sequence[Any], axis: int) -> Any:
    first = trees[0]
    if isinstance(first, dict):
        return {k: tree_concat([t[k] for t in trees], axis) for k in first}
    return np.concatenate(trees, axis=axis)


def tree_reshape_tn(tree: Any) -> Any:
    """``[T, N, ...] -> [T*N, ...]`` (time-major) for every array in the tree."""
    if isinstance(tree, dict):
        return {k: tree_reshape_tn(v) for k, v in tree.items()}
    return tree.reshape(tree.shape[0] * tree.shape[1], *tree.shape[2:])


def take(data: Any, idx: Any) -> Any:
    """Rows ``idx`` of a batch: arrays/tensors indexed on dim 0, dicts recursively, lists itemwise."""
    if isinstance(data, dict):
        return {k: take(v, idx) for k, v in data.items()}
    if isinstance(data, list):
        if isinstance(idx, slice):
            return data[idx]
        if isinstance(idx, torch.Tensor):
            idx = idx.tolist()
        return [data[i] for i in idx]
    return data[idx]


def all_finite(x: Any) -> bool:
    """True if every number in ``x`` (array, scalar, dict/list/tuple of them) is finite; other types pass."""
    if isinstance(x, np.ndarray):
        return not np.issubdtype(x.dtype, np.number) or bool(np.isfinite(x).all())
    if isinstance(x, float | int | np.number):
        return bool(np.isfinite(x))
    if isinstance(x, dict):
        return all(all_finite(v) for v in x.values())
    if isinstance(x, list | tuple):
        return all(all_finite(v) for v in x)
    if isinstance(x, torch.Tensor):
        return bool(torch.isfinite(x).all())
    return True


def _seed_int(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1, np.uint32)[0])


# ---------------------------------------------------------------------------------------------------------
# The rollout record
# ---------------------------------------------------------------------------------------------------------
@dataclass
class Rollout:
    """``horizon`` steps of ``num_envs`` envs. Arrays are ``[T, N]`` float32/bool unless stated.

    ``obs``/``actions``: ``[T, N, ...]`` arrays (or dicts of them) for flat policies, nested lists
    ``[T][N]`` of items for structured ones. ``last_obs``: the observation after the last step (``[N, ...]``
    or a list of N). ``final_obs``: the final observations of truncated episodes (stacked ``[K, ...]`` or a
    list of K) with ``final_index[K, 2]`` = (t, env) of the step that truncated.
    """

    obs: Any
    actions: Any
    log_probs: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    last_obs: Any
    final_obs: Any
    final_index: np.ndarray
    episodes: list[dict[str, float]] = field(default_factory=list)

    @property
    def horizon(self) -> int:
        return self.rewards.shape[0]

    @property
    def num_envs(self) -> int:
        return self.rewards.shape[1]


def concat_rollouts(parts: Sequence[Rollout], structured: bool) -> Rollout:
    """Join rollouts of disjoint env sets (same horizon) along the env axis."""
    if len(parts) == 1:
        return parts[0]
    offsets = np.cumsum([0] + [p.num_envs for p in parts[:-1]])
    if structured:
        obs = [[x for p in parts for x in p.obs[t]] for t in range(parts[0].horizon)]
        actions = [[x for p in parts for x in p.actions[t]] for t in range(parts[0].horizon)]
        last_obs = [x for p in parts for x in p.last_obs]
        final_obs = [x for p in parts for x in p.final_obs]
    else:
        obs = tree_concat([p.obs for p in parts], 1)
        actions = tree_concat([p.actions for p in parts], 1)
        last_obs = tree_concat([p.last_obs for p in parts], 0)
        with_final = [p.final_obs for p in parts if p.final_index.shape[0] > 0]
        final_obs = tree_concat(with_final, 0) if with_final else parts[0].final_obs
    final_index = np.concatenate(
        [p.final_index + np.array([0, o]) for p, o in zip(parts, offsets, strict=True)]
    )
    return Rollout(
        obs=obs,
        actions=actions,
        log_probs=np.concatenate([p.log_probs for p in parts], 1),
        rewards=np.concatenate([p.rewards for p in parts], 1),
        terminated=np.concatenate([p.terminated for p in parts], 1),
        truncated=np.concatenate([p.truncated for p in parts], 1),
        last_obs=last_obs,
        final_obs=final_obs,
        final_index=final_index.astype(np.int64).reshape(-1, 2),
        episodes=[e for p in parts for e in p.episodes],
    )


# ---------------------------------------------------------------------------------------------------------
# One set of envs stepping one policy (used in-process and inside each worker process)
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BatchedEnvFn:
    """Marks an env factory that builds ``num_envs`` envs as one batched object (``factory(num_envs)``),
    for envs that compute observations and rewards with array operations over all their worlds.

    A batched env has ``num_envs``, ``observation_space`` / ``action_space`` (of one env),
    ``reset_one(i, seed) -> obs_i`` and ``step_batch(actions[N]) -> (obs[N], rewards[N], terminated[N],
    truncated[N], infos)`` where ``infos`` maps keys to arrays ``[N]``. It never resets itself; the runner
    calls ``reset_one`` for finished envs (after keeping a truncated env's final observation), or, when the
    env has it, ``reset_many(ids) -> obs[len(ids)]`` once for all the envs that finished a step (the same
    resets as ``reset_one(i, None)`` for each, computed together).
    """

    factory: Callable[[int], Any]

    def __call__(self, num_envs: int = 1) -> Any:
        return self.factory(num_envs)


class EnvList:
    """Independent gymnasium envs presented as one batched env (see :class:`BatchedEnvFn`)."""

    def __init__(self, envs: list[Any]):
        self.envs = envs
        self.num_envs = len(envs)
        self.observation_space = getattr(envs[0], "observation_space", None)
        self.action_space = getattr(envs[0], "action_space", None)

    def reset_one(self, i: int, seed: int | None) -> Any:
        return self.envs[i].reset(seed=seed)[0]

    def step_batch(self, actions: Any) -> tuple[list[Any], np.ndarray, np.ndarray, np.ndarray, dict]:
        n = self.num_envs
        obs, rew = [], np.zeros(n)
        term, trunc = np.zeros(n, bool), np.zeros(n, bool)
        infos: dict[str, np.ndarray] = {}
        for i, env in enumerate(self.envs):
            o, rew[i], term[i], trunc[i], info = env.step(actions[i])
            obs.append(o)
            for key, v in (info.items() if isinstance(info, dict) else ()):
                if isinstance(v, bool | float | int | np.number):
                    infos.setdefault(key, np.full(n, np.nan))[i] = float(v)
        return obs, rew, term, trunc, infos

    def close(self) -> None:
        for env in self.envs:
            close = getattr(env, "close", None)
            if close is not None:
                close()


def make_envs(env_fn: EnvFn, num_envs: int) -> Any:
    """``num_envs`` envs from ``env_fn`` as one batched env."""
    if isinstance(env_fn, BatchedEnvFn):
        return env_fn(num_envs)
    return EnvList([env_fn() for _ in range(num_envs)])


def _action_bounds(space: Any) -> tuple[np.ndarray, np.ndarray] | None:
    low, high = getattr(space, "low", None), getattr(space, "high", None)
    if low is None or high is None:
        return None
    low, high = np.asarray(low, np.float32), np.asarray(high, np.float32)
    return (low, high) if np.isfinite(low).all() and np.isfinite(high).all() else None


class EnvRunner:
    """``num_envs`` envs from ``env_fn``, stepped together; keeps per-episode statistics."""

    def __init__(
        self,
        env_fn: EnvFn,
        num_envs: int,
        seed: int,
        worker_id: int = 0,
        reset_every_iteration: bool = True,
        clip_actions: bool = True,
        unstable_key: str = "sim_unstable",
        mean_info_prefixes: tuple[str, ...] = ("reward/",),
    ):
        self.env = make_envs(env_fn, num_envs)
        self.num_envs = num_envs
        self.seed, self.worker_id = int(seed), int(worker_id)
        self.reset_every_iteration = reset_every_iteration
        self.unstable_key = unstable_key
        self.mean_info_prefixes = tuple(mean_info_prefixes)
        self.bounds = _action_bounds(self.env.action_space) if clip_actions else None
        self.last_info_keys = tuple(getattr(self.env, "episode_info_keys", ()))
        self.device = getattr(self.env, "array_device", None)  # a torch device: the env's arrays live there
        self.obs: Any = None
        self._new_stats()

    def _new_stats(self) -> None:
        n = self.num_envs
        self._ret, self._len = np.zeros(n), np.zeros(n)
        self._flags = {"sim_unstable": np.zeros(n), "nan_guard": np.zeros(n)}
        self._sums: dict[str, np.ndarray] = {}
        self._last: dict[str, np.ndarray] = {}

    def _clear(self, i: int) -> None:
        """Zero env ``i``'s episode statistics (its episode ended)."""
        self._ret[i] = self._len[i] = 0.0
        for arr in (*self._flags.values(), *self._sums.values()):
            arr[i] = 0.0

    def _reset(self, i: int, seed: int | None) -> Any:
        self._clear(i)
        return self.env.reset_one(i, seed)

    def _reset_finished(self, done: np.ndarray, obs: Any) -> None:
        """Reset the envs ``done`` (their episodes were recorded) and write their first observations into
        ``obs``: with one call when the env has ``reset_many(ids)`` (its observations [len(ids), ...]
        computed together), else one ``reset_one`` each."""
        if hasattr(self.env, "reset_many") and len(done):
            for i in done:
                self._clear(i)
            obs[done] = self.env.reset_many(done)
        else:
            for i in done:
                obs[i] = self._reset(i, None)

    def _reset_all(self, iteration: int) -> None:
        self._new_stats()
        first = [self._reset(i, _seed_int(self.seed, iteration, self.worker_id, i)) for i in range(self.num_envs)]
        self.obs = first if isinstance(self.env, EnvList) else np.stack(first)

    @staticmethod
    def _batch(obs: Any, structured: bool) -> Any:
        if isinstance(obs, list):
            return list(obs) if structured else tree_stack(obs)
        return np.array(obs, dtype=np.float32)

    def collect(self, policy: Policy, iteration: int, horizon: int, env_state: Any = None) -> Rollout:
        """Run ``horizon`` steps in every env with ``policy`` and return them as a :class:`Rollout`;
        ``env_state`` (the learner's, see the module docstring) goes to the env first."""
        if env_state is not None:
            self.env.set_learner_state(env_state)
        if self.device is not None:
            return self._collect_on_device(policy, iteration, horizon)
        structured = bool(getattr(policy, "structured", False))
        if self.obs is None or self.reset_every_iteration:
            self._reset_all(iteration)
        gen = self._noise_generator(iteration)
        n = self.num_envs
        obs_t, act_t = [], []
        logp = np.zeros((horizon, n), np.float32)
        rew = np.zeros((horizon, n), np.float32)
        term = np.zeros((horizon, n), bool)
        trunc = np.zeros((horizon, n), bool)
        final_obs, final_index, episodes = [], [], []
        for t in range(horizon):
            batch = self._batch(self.obs, structured)
            actions, lp = policy.act(batch, generator=gen)
            if not structured and not np.isfinite(actions).all():
                raise FloatingPointError(
                    f"policy produced non-finite actions (iteration {iteration}, step {t}): training diverged"
                )
            obs_t.append(batch)
            act_t.append(list(actions) if structured else actions)
            logp[t] = lp
            step_actions = np.clip(actions, *self.bounds) if self.bounds is not None else actions
            nxt, r, te, tr, info = self.env.step_batch(step_actions)
            r = np.asarray(r, np.float64)
            unstable = np.nan_to_num(np.asarray(info.get(self.unstable_key, np.zeros(n)), float)) > 0
            finite = np.isfinite(r) & np.array([all_finite(x) for x in nxt]) if isinstance(nxt, list) else (
                np.isfinite(r) & np.isfinite(np.asarray(nxt)).reshape(n, -1).all(axis=1))
            rew[t], term[t], trunc[t] = self._account(r, np.asarray(te, bool), np.asarray(tr, bool), unstable,
                                                      finite, info)
            done = np.flatnonzero(term[t] | trunc[t])
            for i in done:
                if trunc[t, i] and not term[t, i]:
                    final_obs.append(nxt[i].copy() if isinstance(nxt, np.ndarray) else nxt[i])
                    final_index.append((t, i))
                episodes.append(self._finish(i))
            self._reset_finished(done, nxt)
            self.obs = nxt
        if structured:
            obs, acts, last, fin = obs_t, act_t, list(self.obs), final_obs
        else:
            obs, acts, last = tree_stack(obs_t), tree_stack(act_t), self._batch(self.obs, False)
            fin = tree_stack(final_obs) if final_obs else last[:0]
        return Rollout(
            obs=obs,
            actions=acts,
            log_probs=logp,
            rewards=rew,
            terminated=term,
            truncated=trunc,
            last_obs=last,
            final_obs=fin,
            final_index=np.asarray(final_index, np.int64).reshape(-1, 2),
            episodes=episodes,
        )

    def _noise_generator(self, iteration: int, device: torch.device | None = None) -> torch.Generator:
        """The iteration's action-noise stream (on the env's device for the device path: the policy draws
        its noise where the observations are)."""
        return torch.Generator(device=device or "cpu").manual_seed(_seed_int(self.seed, iteration, self.worker_id,
                                                                              7919))

    def _account(self, r: np.ndarray, te: np.ndarray, tr: np.ndarray, unstable: np.ndarray, finite: np.ndarray,
                 info: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step's episode statistics (the NaN guard, returns, lengths, info sums and last values);
        returns the step's (rewards, terminated, truncated) after the guard."""
        bad = unstable | ~finite
        self._flags["sim_unstable"][unstable] = 1.0
        self._flags["nan_guard"][~unstable & ~finite] = 1.0
        r = np.where(np.isfinite(r), r, 0.0)
        te, tr = te | bad, tr & ~bad
        self._ret += r
        self._len += 1.0
        for key, v in info.items():
            if key.startswith(self.mean_info_prefixes):
                self._sums.setdefault(key, np.zeros(self.num_envs))[:] += np.nan_to_num(np.asarray(v, float))
        for key in self.last_info_keys:
            self._last[key] = np.asarray(info[key], float)
        return r, te, tr

    def _collect_on_device(self, policy: Policy, iteration: int, horizon: int) -> Rollout:
        """The rollout of an env whose arrays are torch tensors on a device (``array_device``): the
        observations, actions, rewards and flags stay on it, resets happen there (``reset_done``), and the
        step's scalars come to the host once, after the last step, where the episode statistics are
        counted as :meth:`collect` counts them. The Rollout's ``obs``/``actions``/``last_obs``/``final_obs``
        are tensors on the device; rewards, flags and log-probabilities are numpy (GAE runs on the host)."""
        device, n = self.device, self.num_envs
        if getattr(policy, "structured", False):
            raise ValueError("an env with device arrays needs a flat policy (observations [N, D])")
        if self.obs is None or self.reset_every_iteration:
            self._new_stats()
            self.obs = self.env.reset_done(torch.ones(n, dtype=torch.bool, device=device),
                                           seed=_seed_int(self.seed, iteration, self.worker_id))
        gen = self._noise_generator(iteration, device)
        bounds = tuple(torch.as_tensor(b, device=device) for b in self.bounds) if self.bounds is not None else None
        steps: dict[str, list[torch.Tensor]] = {}
        for _ in range(horizon):
            actions, lp = (torch.as_tensor(x, device=device) for x in policy.act(self.obs, generator=gen))
            nxt, r, te, tr, info = self.env.step_batch(torch.clamp(actions, *bounds) if bounds else actions)
            unstable = torch.nan_to_num(info[self.unstable_key]) > 0
            finite = torch.isfinite(r) & torch.isfinite(nxt).all(1)
            per_step = {"obs": self.obs, "actions": actions, "log_prob": lp, "reward": r, "terminated": te,
                        "truncated": tr, "unstable": unstable, "finite": finite, "next_obs": nxt,
                        **{f"info:{k}": v for k, v in info.items()
                           if k.startswith(self.mean_info_prefixes) or k in self.last_info_keys}}
            for key, value in per_step.items():
                steps.setdefault(key, []).append(value)
            self.obs = self.env.reset_done(te | tr | unstable | ~finite)
        stacked = {key: torch.stack(values) for key, values in steps.items()}
        bad_actions = ~torch.isfinite(stacked["actions"]).reshape(horizon, -1).all(1)
        host = {key: value.cpu().numpy() for key, value in stacked.items() if key not in ("obs", "actions", "next_obs")}
        if bad_actions.any():
            raise FloatingPointError(f"policy produced non-finite actions (iteration {iteration}, step "
                                     f"{int(bad_actions.nonzero()[0, 0])}): training diverged")
        rew = np.zeros((horizon, n), np.float32)
        term, trunc = np.zeros((horizon, n), bool), np.zeros((horizon, n), bool)
        episodes = []
        for t in range(horizon):
            info = {key[5:]: host[key][t] for key in host if key.startswith("info:")}
            rew[t], term[t], trunc[t] = self._account(host["reward"][t].astype(np.float64), host["terminated"][t],
                                                      host["truncated"][t], host["unstable"][t], host["finite"][t],
                                                      info)
            for i in np.flatnonzero(term[t] | trunc[t]):
                episodes.append(self._finish(i))
                self._clear(i)
        final_index = np.argwhere(trunc & ~term)
        rows = torch.as_tensor(final_index, device=device)
        return Rollout(
            obs=stacked["obs"],
            actions=stacked["actions"],
            log_probs=host["log_prob"].astype(np.float32),
            rewards=rew,
            terminated=term,
            truncated=trunc,
            last_obs=self.obs,
            final_obs=stacked["next_obs"][rows[:, 0], rows[:, 1]],
            final_index=final_index.astype(np.int64).reshape(-1, 2),
            episodes=episodes,
        )

    def _finish(self, i: int) -> dict[str, float]:
        length = max(self._len[i], 1.0)
        out = {"return": float(self._ret[i]), "length": float(self._len[i])}
        for key, v in self._sums.items():
            out[key] = float(v[i] / length)
        for key, v in self._last.items():
            out[key] = float(v[i])
        out.update({key: float(v[i]) for key, v in self._flags.items()})
        return out

    def close(self) -> None:
        close = getattr(self.env, "close", None)
        if close is not None:
            close()


# ---------------------------------------------------------------------------------------------------------
# Samplers
# ---------------------------------------------------------------------------------------------------------
class SerialSampler:
    """All envs in this process, stepped with the trainer's own policy object."""

    def __init__(self, env_fn: EnvFn, num_envs: int = 1, seed: int = 0, **runner_kwargs: Any):
        self.runner = EnvRunner(env_fn, num_envs, seed, 0, **runner_kwargs)
        self.num_envs = num_envs
        self.learner: Any = None

    @property
    def device(self) -> torch.device:
        """Where the rollouts live: the env's ``array_device``, or the CPU for numpy envs."""
        return self.runner.device or torch.device("cpu")

    def collect(self, policy: Policy, iteration: int, horizon: int) -> Rollout:
        ro = self.runner.collect(policy, iteration, horizon, _learner_state(self.learner))
        return _observed(self.learner, ro)

    def close(self) -> None:
        self.runner.close()


def _learner_state(learner: Any) -> Any:
    return learner.env_state() if learner is not None else None


def _observed(learner: Any, ro: Rollout) -> Rollout:
    if learner is not None:
        learner.observe(ro.episodes)
    return ro


def state_to_numpy(state: dict[str, Any]) -> dict[str, Any]:
    """A state_dict with tensors as numpy arrays (cheap, fd-free pickling between processes)."""
    return {k: v.detach().cpu().numpy() if isinstance(v, torch.Tensor) else v for k, v in state.items()}


def state_from_numpy(state: dict[str, Any]) -> dict[str, Any]:
    return {k: torch.from_numpy(v) if isinstance(v, np.ndarray) else v for k, v in state.items()}


def refuse_device_env(runner: EnvRunner) -> None:
    """Worker processes and Ray actors run numpy envs only: a device env's rollout stays on its device in
    the trainer's process (``SerialSampler``), where the policy is."""
    if runner.device is not None:
        raise ValueError(f"the env's arrays are torch tensors on {runner.device}: its rollouts stay on that "
                         "device in the trainer's process, not in worker processes or Ray actors (use "
                         "--num-workers 1 and the process backend)")


def _worker_main(
    conn: Any,
    env_fn: EnvFn,
    policy_blob: bytes,
    worker_id: int,
    num_envs: int,
    seed: int,
    runner_kwargs: dict[str, Any],
) -> None:
    torch.set_num_threads(1)
    try:
        policy = pickle.loads(policy_blob)
        runner = EnvRunner(env_fn, num_envs, seed, worker_id, **runner_kwargs)
        refuse_device_env(runner)
        conn.send(("ready", None))
    except Exception:
        conn.send(("error", traceback.format_exc()))
        return
    while True:
        try:
            cmd, payload = conn.recv()
        except (EOFError, KeyboardInterrupt):
            break
        if cmd == "close":
            runner.close()
            break
        try:
            state, iteration, horizon, env_state = payload
            policy.load_state_dict(state_from_numpy(state))
            conn.send(("ok", runner.collect(policy, iteration, horizon, env_state)))
        except Exception:
            conn.send(("error", traceback.format_exc()))


def default_num_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        return os.cpu_count() or 1


class ParallelSampler:
    """``num_workers`` processes, each with ``envs_per_worker`` envs and its own copy of the policy.

    ``policy`` is pickled once to start the workers (its class must be importable in a child process with
    ``spawn``); afterwards only ``state_dict`` is sent, once per ``collect``. ``start_method``: 'fork'
    (default; workers start in well under a second, measured ~10 s faster than 'spawn' on 2 loaded cores;
    workers use 1 torch thread, so the parent's OpenMP pool is never re-entered) or 'spawn' / 'forkserver'
    (use these if the parent holds GL contexts or other fork-unsafe state).
    """

    def __init__(
        self,
        env_fn: EnvFn,
        policy: Policy,
        num_workers: int,
        envs_per_worker: int = 1,
        seed: int = 0,
        start_method: str = "fork",
        **runner_kwargs: Any,
    ):
        self.num_envs = num_workers * envs_per_worker
        self.structured = bool(getattr(policy, "structured", False))
        self.learner: Any = None
        ctx = mp.get_context(start_method)
        blob = pickle.dumps(policy)
        self.conns, self.procs = [], []
        for w in range(num_workers):
            parent, child = ctx.Pipe()
            proc = ctx.Process(
                target=_worker_main,
                args=(child, env_fn, blob, w, envs_per_worker, seed, runner_kwargs),
                daemon=True,
            )
            proc.start()
            child.close()
            self.conns.append(parent)
            self.procs.append(proc)
        for w, conn in enumerate(self.conns):
            self._recv(conn, w)

    def _recv(self, conn: Any, w: int) -> Any:
        try:
            status, payload = conn.recv()
        except EOFError as exc:
            self.close()
            raise RuntimeError(f"rollout worker {w} died (exit code {self.procs[w].exitcode})") from exc
        if status == "error":
            self.close()
            raise RuntimeError(f"rollout worker {w} failed:\n{payload}")
        return payload

    def collect(self, policy: Policy, iteration: int, horizon: int) -> Rollout:
        state = state_to_numpy(policy.state_dict())
        env_state = _learner_state(self.learner)
        for conn in self.conns:
            conn.send(("collect", (state, iteration, horizon, env_state)))
        parts = [self._recv(conn, w) for w, conn in enumerate(self.conns)]
        return _observed(self.learner, concat_rollouts(parts, self.structured))

    def close(self) -> None:
        for conn in self.conns:
            try:
                conn.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for proc in self.procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()
        self.conns, self.procs = [], []

    def __del__(self) -> None:  # best effort; trainers call close()
        if getattr(self, "procs", None):
            self.close()
