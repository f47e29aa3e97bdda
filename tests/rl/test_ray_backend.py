"""The Ray rollout backend against the process backend: same PPO run, a killed worker, resume across them.

One local Ray instance (2 CPUs) serves the module. Starting Ray and its actors (each imports torch and
MuJoCo) dominates the time, so the PPO runs are tiny and the process-backend references are trained
before Ray starts (forking a process that runs Ray's threads is not safe).
"""

from __future__ import annotations

import functools
import logging
import os
import shutil
import signal
import sys
from pathlib import Path

import pytest
import torch

import tests.rl.rl_testenvs as envs
from anima.errors import ConfigError
from anima.rl.policies import GaussianMLPPolicy
from anima.rl.ppo import PPOConfig, PPOTrainer
from anima.rl.rollout import BatchedEnvFn

ray = pytest.importorskip("ray")
from anima.rl.ray_backend import RaySampler, connect  # noqa: E402 (needs ray)

pytestmark = pytest.mark.ray

TINY = {"hidden": (16, 16), "value_hidden": (16, 16), "activation": "tanh", "tensorboard": False}
CFG = PPOConfig(iterations=2, steps_per_iteration=256, num_workers=2, envs_per_worker=2, epochs=2,
                minibatch_size=64, seed=3, policy_lr=1e-3, **TINY)
REPO = Path(__file__).resolve().parents[2]


class KillOnceEnv(envs.PointMassEnv):
    """The point mass, except that the first env (over all processes) to reach its ``kill_at``-th step
    SIGKILLs its own process; ``marker`` (created atomically) records that the kill happened."""

    def __init__(self, marker: str, kill_at: int):
        super().__init__()
        self.marker, self.kill_at, self.steps = marker, kill_at, 0

    def step(self, action):
        self.steps += 1
        if self.steps == self.kill_at:
            try:
                os.close(os.open(self.marker, os.O_CREAT | os.O_EXCL))
            except FileExistsError:
                pass
            else:
                os.kill(os.getpid(), signal.SIGKILL)
        return super().step(action)


def _params(policy) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in policy.state_dict().values() if isinstance(p, torch.Tensor)])


def _train(cfg: PPOConfig, env_fn, run_dir: Path | None = None, resume: bool = False):
    trainer = PPOTrainer(cfg, env_fn, run_dir=run_dir, resume=resume)
    return trainer, trainer.train()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Process backend: a straight 2-iteration run and a 1-iteration run's folder (for resuming)."""
    half = tmp_path_factory.mktemp("half")
    _train(PPOConfig(**{**CFG.__dict__, "iterations": 1}), envs.PointMassEnv, half)
    return _train(CFG, envs.PointMassEnv)[1], half


@pytest.fixture(scope="module")
def local_ray(reference):  # after `reference`: its process workers fork before Ray's threads exist
    # Ray's worker processes must import this test module (the envs' classes) like the driver does
    os.environ["PYTHONPATH"] = os.pathsep.join([str(REPO), *sys.path])
    assert connect(num_cpus=2)  # (retries once if a loaded machine misses Ray's start window)
    yield
    ray.shutdown()


def test_ray_backend_runs_the_same_ppo_as_the_process_backend(reference, local_ray):
    want, _ = reference
    trainer, got = _train(PPOConfig(**{**CFG.__dict__, "backend": "ray"}), envs.PointMassEnv)
    assert trainer.sampler.num_envs == 4 and got.state.iteration == 2
    assert torch.equal(_params(got.policy), _params(want.policy))
    for g, w in zip(got.history, want.history, strict=True):
        assert g["charts/episode_return"] == w["charts/episode_return"]
        assert g["losses/value_loss"] == w["losses/value_loss"]


def test_killed_worker_is_replaced_and_a_resumed_run_goes_on(reference, local_ray, tmp_path, caplog):
    """Resume the process backend's checkpoint on Ray; a worker dies mid-iteration; same final policy."""
    want, half = reference
    run = tmp_path / "run"
    shutil.copytree(half, run)
    marker = tmp_path / "killed"
    env_fn = functools.partial(KillOnceEnv, str(marker), 20)  # dies at step 20 of the iteration's 64 per env
    with caplog.at_level(logging.WARNING, logger="anima.rl.ray_backend"):
        trainer, got = _train(PPOConfig(**{**CFG.__dict__, "backend": "ray"}), env_fn, run, resume=True)
    assert marker.exists() and trainer.sampler.restarts == 1
    assert "died in iteration 1" in caplog.text and "re-collected" in caplog.text
    assert got.state.iteration == 2 and len(got.history) == 1
    assert torch.equal(_params(got.policy), _params(want.policy))
    assert got.history[0]["charts/episode_return"] == want.history[1]["charts/episode_return"]


def test_unknown_backend_is_refused():
    with pytest.raises(ConfigError, match="backend"):
        PPOConfig(backend="spark")


def test_more_workers_than_cluster_cpus_is_refused_before_any_actor_starts(local_ray):
    with pytest.raises(ConfigError, match="num_workers 3 > the Ray cluster's 2 CPUs"):
        RaySampler(envs.PointMassEnv, GaussianMLPPolicy(2, 1, hidden=(8,), value_hidden=(8,)), num_workers=3)
    assert ray.is_initialized()  # the test's own connection is kept


def test_an_env_with_device_arrays_is_refused_by_ray_actors(local_ray):
    """A device env's rollouts stay in the trainer's process: an actor says so instead of collecting them."""
    env_fn = BatchedEnvFn(functools.partial(envs.Line, device=torch.device("cpu")))
    with pytest.raises(RuntimeError, match="not in worker processes or Ray actors"):
        RaySampler(env_fn, GaussianMLPPolicy(2, 1, hidden=(8,), value_hidden=(8,)), num_workers=1, envs_per_worker=2)
