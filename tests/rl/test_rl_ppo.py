"""PPO: loss on a hand example, NaN guard, samplers, exact resume, and a smoke run that learns."""

from __future__ import annotations

import csv
import functools
import math
import time

import numpy as np
import pytest
import torch

import tests.rl.rl_testenvs as envs
from anima.checkpoint import load_checkpoint
from anima.errors import CheckpointError, ConfigError
from anima.rl.evaluate import evaluate_policy
from anima.rl.policies import GaussianMLPPolicy
from anima.rl.ppo import PPOConfig, PPOTrainer, load_policy, ppo_loss, train
from anima.rl.rollout import EnvRunner, ParallelSampler, SerialSampler, concat_rollouts

TINY = {"hidden": (16, 16), "value_hidden": (16, 16), "activation": "tanh", "tensorboard": False}


def test_ppo_loss_hand_example():
    old = torch.zeros(3)
    new = torch.log(torch.tensor([1.5, 0.5, 1.1])).requires_grad_()
    adv = torch.tensor([1.0, -1.0, 2.0])
    values, returns = torch.tensor([1.0, 2.0, 0.0]), torch.tensor([0.0, 4.0, 0.0])
    entropy = torch.tensor([0.3, 0.5, 0.1])
    loss, stats = ppo_loss(new, old, adv, values, returns, entropy, clip=0.2, vf_coef=0.5, ent_coef=0.1)
    # policy: -(min(1.5, 1.2)*1 + min(-0.5, -0.8) + min(2.2, 2.4)) / 3 = -(1.2 - 0.8 + 2.2) / 3
    assert float(stats["policy_loss"]) == pytest.approx(-2.6 / 3, abs=1e-6)
    assert float(stats["value_loss"]) == pytest.approx(0.5 * (1 + 4 + 0) / 3, abs=1e-6)
    assert float(loss.detach()) == pytest.approx(-2.6 / 3 + 0.5 * 5 / 6 - 0.1 * 0.3, abs=1e-6)
    assert float(stats["clip_frac"]) == pytest.approx(2 / 3)
    kl = np.mean([r - 1 - math.log(r) for r in (1.5, 0.5, 1.1)])
    assert float(stats["approx_kl"]) == pytest.approx(kl, abs=1e-6)
    loss.backward()
    # clipped samples carry no gradient; the unclipped one gets -ratio * A / B
    torch.testing.assert_close(new.grad, torch.tensor([0.0, 0.0, -1.1 * 2.0 / 3]))


def test_value_clipping_takes_the_pessimistic_error():
    _, stats = ppo_loss(
        torch.zeros(1),
        torch.zeros(1),
        torch.zeros(1),
        torch.tensor([3.0]),
        torch.tensor([3.0]),
        torch.zeros(1),
        0.2,
        old_values=torch.tensor([0.0]),
        value_clip=1.0,
    )
    assert float(stats["value_loss"]) == pytest.approx(0.5 * (1.0 - 3.0) ** 2)


def test_nan_guard_ends_episodes_and_counts_them():
    pol = GaussianMLPPolicy(2, 1, hidden=(8,), value_hidden=(8,))
    sampler = SerialSampler(envs.NaNEnv, num_envs=1, seed=0)
    ro = sampler.collect(pol, iteration=0, horizon=40)
    assert np.isfinite(ro.rewards).all() and np.isfinite(ro.obs).all()
    eps = ro.episodes
    # episode kinds cycle: NaN obs at step 3, inf reward at step 5, sim_unstable at step 7
    assert [e["length"] for e in eps[:4]] == [3, 5, 7, 3]
    assert [e["nan_guard"] for e in eps[:4]] == [1, 1, 0, 1]
    assert [e["sim_unstable"] for e in eps[:4]] == [0, 0, 1, 0]
    # episodes of 3, 5, 7, 3, 5, 7, ... steps end (terminated, no bootstrap) at these step indices
    assert np.flatnonzero(ro.terminated[:, 0]).tolist() == [2, 7, 14, 17, 22, 29, 32, 37]
    assert not ro.truncated.any()
    assert ro.rewards[7, 0] == 0.0  # the inf reward became 0
    cfg = PPOConfig(iterations=1, steps_per_iteration=40, num_workers=1, minibatch_size=20, epochs=1, **TINY)
    res = train(cfg, envs.NaNEnv)
    m = res.history[0]
    assert m["charts/nan_guard"] >= 3 and m["charts/sim_unstable"] >= 1
    assert all(torch.isfinite(p).all() for p in res.policy.parameters())


def test_parallel_sampler_equals_in_process_runners():
    torch.manual_seed(0)
    pol = GaussianMLPPolicy(2, 1, hidden=(8,), value_hidden=(8,))
    par = ParallelSampler(envs.PointMassEnv, pol, num_workers=2, envs_per_worker=2, seed=5)
    try:
        with torch.no_grad():  # weights change after the workers started: the broadcast must carry them
            for p in pol.parameters():
                p.add_(0.3)
        pol.update_normalizer(np.random.default_rng(0).normal(size=(100, 2)))
        got = par.collect(pol, iteration=3, horizon=50)
    finally:
        par.close()
    runners = [EnvRunner(envs.PointMassEnv, 2, seed=5, worker_id=w) for w in range(2)]
    want = concat_rollouts([r.collect(pol, 3, 50) for r in runners], structured=False)
    for name in (
        "obs",
        "actions",
        "log_probs",
        "rewards",
        "terminated",
        "truncated",
        "last_obs",
        "final_obs",
        "final_index",
    ):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    assert got.obs.shape == (50, 4, 2) and got.obs.dtype == np.float32
    assert got.final_index.shape[0] == 4  # 40-step episodes: one truncation per env in 50 steps


def _raise_on_build():
    raise ValueError("no such clip")


def test_worker_errors_surface():
    pol = GaussianMLPPolicy(2, 1, hidden=(8,), value_hidden=(8,))
    with pytest.raises(RuntimeError, match="no such clip"):
        ParallelSampler(_raise_on_build, pol, num_workers=2)


def _params(policy):
    return torch.cat(
        [p.detach().flatten() for p in policy.state_dict().values() if isinstance(p, torch.Tensor)]
    )


def test_resume_continues_exactly(tmp_path):
    cfg = PPOConfig(
        iterations=4,
        steps_per_iteration=256,
        num_workers=1,
        envs_per_worker=2,
        epochs=2,
        minibatch_size=64,
        checkpoint_every=2,
        seed=3,
        policy_lr=1e-3,
        **TINY,
    )
    straight = train(cfg, envs.PointMassEnv, run_dir=tmp_path / "a")
    first = train(PPOConfig(**{**cfg.__dict__, "iterations": 2}), envs.PointMassEnv, run_dir=tmp_path / "b")
    assert first.state.iteration == 2
    resumed = train(cfg, envs.PointMassEnv, run_dir=tmp_path / "b", resume=True)
    assert resumed.state.iteration == 4 and len(resumed.history) == 2
    assert torch.equal(_params(straight.policy), _params(resumed.policy))
    assert resumed.policy.normalizer.rms.count == straight.policy.normalizer.rms.count
    assert resumed.history[-1]["losses/value_loss"] == straight.history[-1]["losses/value_loss"]
    with open(tmp_path / "b" / "progress.csv") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["iteration"]) for r in rows] == [1, 2, 3, 4]
    # the checkpoint rebuilds the policy, a config change is refused, corruption is detected
    assert torch.equal(_params(load_policy(tmp_path / "b" / "checkpoint.pt")), _params(resumed.policy))
    with pytest.raises(ConfigError, match="gamma"):
        PPOTrainer(
            PPOConfig(**{**cfg.__dict__, "gamma": 0.9}),
            envs.PointMassEnv,
            run_dir=tmp_path / "b",
            resume=True,
        )
    raw = bytearray((tmp_path / "b" / "checkpoint.pt").read_bytes())
    raw[-10] ^= 0xFF
    (tmp_path / "b" / "checkpoint.pt").write_bytes(bytes(raw))
    with pytest.raises(CheckpointError):
        load_checkpoint(tmp_path / "b" / "checkpoint.pt")


def test_same_seed_same_run_different_seed_different_run():
    cfg = PPOConfig(iterations=2, steps_per_iteration=128, num_workers=1, epochs=1, minibatch_size=64, **TINY)
    a, b = train(cfg, envs.PointMassEnv), train(cfg, envs.PointMassEnv)
    c = train(PPOConfig(**{**cfg.__dict__, "seed": 1}), envs.PointMassEnv)
    assert torch.equal(_params(a.policy), _params(b.policy))
    assert not torch.equal(_params(a.policy), _params(c.policy))


def test_invalid_config_fails_early():
    with pytest.raises(ConfigError, match="clip"):
        PPOConfig(clip=0.0)
    with pytest.raises(ConfigError, match="start_method"):
        PPOConfig(start_method="thread")


def test_smoke_training_improves_return(tmp_path):
    env_fn = functools.partial(envs.PointMassEnv, horizon=40)
    cfg = PPOConfig(
        iterations=10,
        steps_per_iteration=2048,
        num_workers=2,
        envs_per_worker=4,
        epochs=5,
        minibatch_size=256,
        policy_lr=3e-3,
        value_lr=3e-3,
        log_std=-0.7,
        seed=0,
        hidden=(32, 32),
        value_hidden=(32, 32),
        activation="tanh",
    )
    before = GaussianMLPPolicy(2, 1, hidden=(32, 32), value_hidden=(32, 32), activation="tanh")
    r0 = np.mean([e["return"] for e in evaluate_policy(before, env_fn, episodes=20, seed=100)])
    res = train(cfg, env_fn, run_dir=tmp_path)
    r1 = np.mean([e["return"] for e in evaluate_policy(res.policy, env_fn, episodes=20, seed=100)])
    assert r0 < -8 and r1 > r0 + 6, (r0, r1)
    last = res.history[-1]
    for key in (
        "losses/approx_kl",
        "losses/clip_frac",
        "losses/explained_variance",
        "perf/steps_per_s",
        "charts/episode_return",
        "charts/episode_length",
        "reward/dist",
    ):
        assert key in last and math.isfinite(last[key]), key
    assert last["charts/episode_length"] == 40
    assert (tmp_path / "tb").is_dir() and (tmp_path / "checkpoint.pt").is_file()
    with open(tmp_path / "progress.csv") as f:
        assert len(list(csv.DictReader(f))) == 10


def test_behaviour_log_probs_are_recomputed_under_the_updated_normalizer():
    """Before the first gradient step the ratio must be exactly 1: the stored log-probs are those of the
    policy under the normaliser the update will use, not the one the workers sampled with."""
    from anima.rl.ppo import prepare_batch

    cfg = PPOConfig(steps_per_iteration=64, num_workers=1, envs_per_worker=2, **TINY)
    policy = GaussianMLPPolicy(2, 1, hidden=(16, 16), value_hidden=(16, 16), activation="tanh")
    sampler = SerialSampler(envs.PointMassEnv, num_envs=2, seed=0)
    rollout = sampler.collect(policy, 0, 32)
    policy.update_normalizer(rollout.obs.reshape(-1, 2) * 10.0 + 3.0)  # statistics far from the sampled ones
    batch, stats = prepare_batch(policy, rollout, cfg)
    with torch.no_grad():
        fresh, _, _ = policy.evaluate(batch.obs, batch.actions)
    torch.testing.assert_close(batch.log_probs, fresh)
    assert not np.allclose(batch.log_probs.numpy(), rollout.log_probs.reshape(-1), atol=1e-3)
    assert stats["charts/logp_shift_clipped_frac"] > 0


def test_training_time_counts_evaluations_and_checkpoints():
    """Time to success is wall-clock: time spent in progress_fn (evaluations) is training time too."""
    cfg = PPOConfig(iterations=3, steps_per_iteration=64, num_workers=1, epochs=1, minibatch_size=64, **TINY)
    trainer = PPOTrainer(cfg, envs.PointMassEnv)
    trainer.progress_fn = lambda iteration, metrics: time.sleep(0.3)
    started = time.perf_counter()
    result = trainer.train()
    wall = time.perf_counter() - started
    assert result.state.elapsed_s >= 0.9  # the three sleeps
    assert result.state.elapsed_s == pytest.approx(wall, abs=0.25)


def test_resume_with_a_new_learning_rate_applies_it(tmp_path):
    cfg = PPOConfig(iterations=1, steps_per_iteration=64, num_workers=1, epochs=1, minibatch_size=32,
                    policy_lr=1e-3, value_lr=1e-3, **TINY)
    train(cfg, envs.PointMassEnv, run_dir=tmp_path / "run")
    slower = PPOConfig(**{**cfg.__dict__, "iterations": 2, "policy_lr": 1e-5})
    trainer = PPOTrainer(slower, envs.PointMassEnv, run_dir=tmp_path / "run", resume=True)
    lrs = {g["name"]: g["lr"] for g in trainer.optimizer.param_groups}
    assert lrs == {"policy": 1e-5, "value": 1e-3}  # not the checkpoint's 1e-3 for the policy
    trainer.close()
