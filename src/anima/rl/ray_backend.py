"""Rollouts on a Ray cluster: the workers of :class:`~anima.rl.rollout.ParallelSampler` as Ray actors.

:class:`RaySampler` has the samplers' interface (``collect(policy, iteration, horizon) -> Rollout``,
``num_envs``, ``learner``, ``close``). Worker ``w`` is an actor holding an :class:`EnvRunner` with
``worker_id = w`` and its own copy of the policy, exactly as process worker ``w`` does, so for the same seed
and worker count the two backends return the same arrays (the rollout is a pure function of the weights, the
iteration and the worker ids; see ``anima.rl.rollout``). The learner stays in the driver: once per iteration
the policy state (weights and normaliser statistics) is put into Ray's object store once and every actor
reads it from there.

Cluster: ``address`` names a running Ray cluster (``ray start --head`` prints it; ``auto`` finds a local
one); empty starts a local Ray instance with ``num_cpus = num_workers`` and shuts it down on ``close``. A
driver that is already connected (``ray.init`` was called, or this runs inside a Ray task) keeps its
connection. ``num_workers = 0`` means one actor per CPU of the cluster; more workers than the cluster's
CPUs are refused (each actor takes one CPU, and the extra ones would wait forever).

Fault tolerance: the actors are created with Ray's ``max_restarts`` / ``max_task_retries``, so when a
worker's process dies mid-iteration (killed, out of memory, its node gone) Ray starts a new one (same
constructor arguments, same ``worker_id``) and runs that worker's ``collect`` again there; the other
workers' shares are kept. With ``reset_every_iteration`` (the default) the re-collected share equals the
lost one, so the run is the same as if nothing had happened. Each replacement is logged (logger
``anima.rl.ray_backend``, warning) and counted in ``RaySampler.restarts``. An exception raised by the env
or policy code is a bug, not a lost machine: it is not retried and surfaces as ``RuntimeError`` with the
worker's traceback, like the process backend's.
"""

from __future__ import annotations

import logging
import os
import pickle
import traceback
import uuid
from typing import Any

import numpy as np
import ray
import torch
from ray.exceptions import RayActorError, RayTaskError

from anima.errors import ConfigError
from anima.rl.policies import Policy
from anima.rl.rollout import (
    EnvFn,
    EnvRunner,
    Rollout,
    _learner_state,
    _observed,
    concat_rollouts,
    default_num_workers,
    refuse_device_env,
    state_from_numpy,
    state_to_numpy,
)

log = logging.getLogger(__name__)

LOCAL_START_ATTEMPTS = 3  # Ray gives its raylet a fixed 30 s to register; a loaded machine can miss that
RETRIES_PER_CALL = 3  # a worker that dies this many times in one collect is a crash loop, not bad luck


class RolloutActor:
    """One rollout worker (wrapped by ``ray.remote`` in :class:`RaySampler`); each incarnation has its
    own ``token``, so the driver can tell a restarted actor from the one it started.

    ``setup`` is ``[ref]``, ``ref`` naming ``(env_fn, pickled policy)`` in the object store (the driver holds
    it, so a restarted actor can read it again; a bare ref would make Ray warn that a restart could lose
    it). A failure to build the envs or the policy is kept and raised by the first method call: raised in
    the constructor, it would make Ray restart the actor again and again (a bad clip path is not a lost
    machine)."""

    def __init__(self, setup: list[Any], worker_id: int, num_envs: int, seed: int, runner_kwargs: dict[str, Any]):
        torch.set_num_threads(1)  # one CPU per actor, as in the process workers
        self.token = uuid.uuid4().hex
        self.build_error = ""
        try:
            env_fn, policy_blob = ray.get(setup[0])
            self.policy = pickle.loads(policy_blob)
            self.runner = EnvRunner(env_fn, num_envs, seed, worker_id, **runner_kwargs)
            refuse_device_env(self.runner)
        except Exception:
            self.build_error = traceback.format_exc()

    def identity(self) -> tuple[str, int]:
        if self.build_error:
            raise RuntimeError(self.build_error)
        return self.token, os.getpid()

    def collect(self, state: dict[str, Any], iteration: int, horizon: int,
                env_state: Any) -> tuple[tuple[str, int], Rollout]:
        # arrays from Ray's object store are read-only views; torch wants writable ones (a small copy)
        writable = {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in state.items()}
        self.policy.load_state_dict(state_from_numpy(writable))
        return self.identity(), self.runner.collect(self.policy, iteration, horizon, env_state)


def connect(address: str = "", num_cpus: int = 0) -> bool:
    """Connect this process to Ray: to the cluster at ``address``, else to a new local instance with
    ``num_cpus`` CPUs (0 = this machine's cores). Returns True when this call made the connection (the
    caller then owns it and calls ``ray.shutdown``), False when one existed already."""
    if ray.is_initialized():
        return False
    if address:
        ray.init(address=address, log_to_driver=True)
        return True
    for attempt in range(1, LOCAL_START_ATTEMPTS + 1):
        try:
            ray.init(num_cpus=num_cpus or default_num_workers(), include_dashboard=False, log_to_driver=True)
            return True
        except Exception as exc:  # Ray raises a bare Exception when its raylet misses its fixed 30 s window
            ray.shutdown()
            if attempt == LOCAL_START_ATTEMPTS or "timed out during startup" not in str(exc):
                raise
            log.warning("the local Ray instance did not start in time (attempt %d of %d; machine busy?)",
                        attempt, LOCAL_START_ATTEMPTS)
    raise AssertionError("unreachable")


def cluster_cpus() -> int:
    """CPUs of the connected Ray cluster (at least 1)."""
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


class RaySampler:
    """``num_workers`` Ray actors (0 = one per cluster CPU), each with ``envs_per_worker`` envs; see the
    module docstring. ``policy`` is pickled once to build the actors (its class must be importable on the
    cluster's workers); afterwards only its ``state_dict`` travels, once per ``collect``."""

    def __init__(
        self,
        env_fn: EnvFn,
        policy: Policy,
        num_workers: int = 0,
        envs_per_worker: int = 1,
        seed: int = 0,
        address: str = "",
        **runner_kwargs: Any,
    ):
        self.owns_connection = connect(address, num_workers)
        self.num_workers = num_workers or cluster_cpus()
        if self.num_workers > cluster_cpus():
            self.close()
            raise ConfigError(f"num_workers {self.num_workers} > the Ray cluster's {cluster_cpus()} CPUs "
                              "(each rollout actor takes one; the others would never start)")
        self.num_envs = self.num_workers * envs_per_worker
        self.structured = bool(getattr(policy, "structured", False))
        self.learner: Any = None
        self.restarts = 0
        actor_cls = ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=RETRIES_PER_CALL)(RolloutActor)
        self.setup_ref = ray.put((env_fn, pickle.dumps(policy)))  # held while the actors may restart
        self.actors = [actor_cls.remote([self.setup_ref], w, envs_per_worker, seed, runner_kwargs)
                       for w in range(self.num_workers)]
        self.identities = self._get([a.identity.remote() for a in self.actors], "start")

    def _get(self, refs: list[Any], what: str) -> list[Any]:
        """``ray.get`` with the worker's own error message (as the process backend reports it)."""
        results = []
        for w, ref in enumerate(refs):
            try:
                results.append(ray.get(ref))
            except RayTaskError as exc:
                self.close()
                raise RuntimeError(f"rollout worker {w} failed ({what}):\n{exc}") from exc
            except RayActorError as exc:
                self.close()
                raise RuntimeError(f"rollout worker {w} died ({what}) and could not be replaced:\n{exc}") from exc
        return results

    def collect(self, policy: Policy, iteration: int, horizon: int) -> Rollout:
        state_ref = ray.put(state_to_numpy(policy.state_dict()))
        env_state = _learner_state(self.learner)
        refs = [a.collect.remote(state_ref, iteration, horizon, env_state) for a in self.actors]
        results = self._get(refs, f"iteration {iteration}")
        for w, (identity, _) in enumerate(results):
            if identity != self.identities[w]:
                self._log_replacement(w, iteration, identity)
        return _observed(self.learner, concat_rollouts([ro for _, ro in results], self.structured))

    def _log_replacement(self, w: int, iteration: int, identity: tuple[str, int]) -> None:
        self.restarts += 1
        log.warning("rollout worker %d (pid %d) died in iteration %d; Ray replaced it (pid %d), which "
                    "re-collected its share", w, self.identities[w][1], iteration, identity[1])
        self.identities[w] = identity

    def close(self) -> None:
        for actor in getattr(self, "actors", []) if ray.is_initialized() else []:
            ray.kill(actor, no_restart=True)
        self.actors = []
        if getattr(self, "owns_connection", False):
            ray.shutdown()
            self.owns_connection = False

    def __del__(self) -> None:  # best effort; trainers call close()
        if getattr(self, "actors", None):
            self.close()
