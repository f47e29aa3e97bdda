"""The imitation env's device path: the same step math on torch tensors (float32) as on numpy arrays.

No Warp needed: :class:`TorchOfC` gives the env torch float32 tensors holding the state of a MuJoCo C
backend, either the state of another (numpy) env's backend, which that env steps (``replay``: both envs
then see the same states, so their features must agree to float32 rounding), or its own backend, which it
steps (a real physics for resets and training). The Warp backend's own device path is tested with
``pytest -m warp`` (tests/sim/test_warp_physics.py).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import torch

from anima.rl.ppo import PPOConfig, PPOTrainer
from anima.rl.rollout import BatchedEnvFn
from anima.sim.imitation import ImitationConfig, ImitationVecEnv
from anima.sim.physics import DERIVED_FIELDS, STATE_FIELDS, BatchPhysics

from .make_env_golden import tracking_motions

WORLDS = 3
INPUTS = ("ctrl", "qfrc_applied", "xfrc_applied")


class TorchOfC:
    """The physics interface with float32 torch tensors over a MuJoCo C :class:`BatchPhysics`. ``replay``:
    ``step`` does not step; it reads the source's state (stepped by the numpy env that owns it) and keeps
    the inputs the env wrote (``sent``) for comparison. Otherwise ``step`` sends the inputs and steps."""

    def __init__(self, source: BatchPhysics, replay: bool):
        self.source, self.replay = source, replay
        self.model, self.num_worlds = source.model, source.num_worlds
        self.unstable = np.zeros(source.num_worlds, bool)  # what the replayed step reported
        self.sent: dict[str, torch.Tensor] = {}
        self.read()

    def read(self) -> None:
        for name in STATE_FIELDS + DERIVED_FIELDS:
            setattr(self, name, torch.tensor(getattr(self.source, name), dtype=torch.float32))

    def step(self, nstep: int) -> torch.Tensor:
        self.sent = {name: getattr(self, name).clone() for name in INPUTS}
        if not self.replay:
            for name in INPUTS:
                getattr(self.source, name)[:] = getattr(self, name).double().numpy()
            self.unstable = self.source.step(nstep)
        self.read()
        return torch.as_tensor(self.unstable)

    def set_state(self, ids, qpos, qvel) -> None:
        if not self.replay:
            self.source.set_state(np.asarray(ids), np.asarray(qpos, np.float64), np.asarray(qvel, np.float64))
        self.read()

    def reset_where(self, mask: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        ids = [] if self.replay else np.flatnonzero(mask.numpy())
        if len(ids):
            self.set_state(ids, qpos.numpy()[ids], qvel.numpy()[ids])
        self.read()


def torch_env(cfg: ImitationConfig, source: BatchPhysics | None, motions=None,
              num_envs: int = WORLDS) -> ImitationVecEnv:
    """The env on torch tensors over ``source`` (replayed), or over its own C backend (``source`` None)."""

    class TorchEnv(ImitationVecEnv):
        def _build_physics(self, num_envs: int) -> TorchOfC:
            own = source is None
            return TorchOfC(BatchPhysics(self.model, num_envs, velocities=self.tracking) if own else source,
                            replay=not own)

    return TorchEnv(cfg, num_envs if source is None else source.num_worlds, motions)


CASES = {
    "implicit": ImitationConfig(rfc="implicit"),
    "explicit": ImitationConfig(rfc="explicit"),
    "tracking": ImitationConfig(observation="tracking", phase_obs=False, segment_seconds=0.4, future_frames=(1, 3, 9)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_torch_step_math_equals_numpy_on_the_same_states(case):
    """Observations, rewards, every reward term and info entry, terminations and the inputs the step
    writes (PD targets, residual forces) agree between the numpy env and the torch env fed its states."""
    cfg = CASES[case]
    motions = tracking_motions() if cfg.observation == "tracking" else None
    numpy_env = ImitationVecEnv(cfg, WORLDS, motions)
    device_env = torch_env(cfg, numpy_env.physics, motions)
    for name in ("t", "clip", "episode_start", "segment"):  # the numpy env's episodes, on the torch env
        setattr(device_env, name, torch.as_tensor(getattr(numpy_env, name).copy()))
    device_env.physics.read()
    np.testing.assert_allclose(device_env.observe().numpy(), numpy_env.observe(), rtol=1e-4, atol=1e-4)
    rng = np.random.default_rng(3)
    ended = np.zeros(WORLDS, bool)
    for _ in range(14):  # as make_env_golden: long enough for some worlds to fall
        actions = rng.standard_normal((WORLDS, *numpy_env.action_space.shape)).astype(np.float32)
        obs, reward, terminated, truncated, info = numpy_env.step_batch(actions)
        device_env.physics.unstable = info["sim_unstable"] > 0
        obs_t, reward_t, terminated_t, truncated_t, info_t = device_env.step_batch(torch.as_tensor(actions))
        assert isinstance(obs_t, torch.Tensor) and obs_t.dtype == torch.float32
        np.testing.assert_allclose(obs_t.numpy(), obs, rtol=1e-4, atol=1e-3)
        np.testing.assert_allclose(reward_t.numpy(), reward, atol=2e-3)
        assert sorted(info_t) == sorted(info)
        for key in info:
            np.testing.assert_allclose(info_t[key].numpy(), info[key], rtol=1e-4, atol=2e-3, err_msg=key)
        np.testing.assert_array_equal(terminated_t.numpy(), terminated)
        np.testing.assert_array_equal(truncated_t.numpy(), truncated)
        for name in INPUTS:  # PD targets and residual forces, written before the (replayed) step
            np.testing.assert_allclose(device_env.physics.sent[name].numpy(), getattr(numpy_env.physics, name),
                                       rtol=1e-4, atol=1e-3, err_msg=name)
        ended |= terminated
    assert ended.any()  # the noise made worlds fall: terminations were compared too


def count_host_reads(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Patch every torch.Tensor method through which a tensor's values reach the host (Python numbers,
    numpy arrays, a CPU copy); the list returned collects the names of the calls."""
    calls: list[str] = []
    for method in ("cpu", "numpy", "item", "tolist", "__array__", "__bool__", "__float__", "__int__"):
        original = getattr(torch.Tensor, method)
        monkeypatch.setattr(torch.Tensor, method,
                            lambda self, *a, _m=method, _f=original, **k: (calls.append(_m), _f(self, *a, **k))[1])
    return calls


def test_torch_step_copies_nothing_to_the_host(monkeypatch):
    """The env's step and resets on tensors read no tensor back to the host: every way a tensor's
    values reach Python or numpy is counted and must not be called."""
    numpy_env = ImitationVecEnv(ImitationConfig(), WORLDS)
    device_env = torch_env(ImitationConfig(), numpy_env.physics)
    calls = count_host_reads(monkeypatch)
    actions = torch.zeros((WORLDS, *device_env.action_space.shape))
    for _ in range(2):
        device_env.step_batch(actions)
    device_env.reset_done(torch.tensor([True, False, True]), seed=1)
    monkeypatch.undo()
    assert calls == []


def test_device_resets_start_the_chosen_worlds_at_reference_frames():
    cfg = ImitationConfig(observation="tracking", phase_obs=False, segment_seconds=0.4, future_frames=(1, 3))
    env = torch_env(cfg, None, tracking_motions())
    before = {name: getattr(env, name).clone() for name in ("t", "clip", "segment")}
    qpos_before = env.physics.qpos.clone()
    done = torch.tensor([True, False, True])
    obs = env.reset_done(done, seed=5)
    keep = ~done
    for name, value in before.items():
        assert torch.equal(getattr(env, name)[keep], value[keep]), name
    assert torch.equal(env.physics.qpos[keep], qpos_before[keep])
    assert torch.equal(env.t, env.episode_start)
    seg = env.segment[done].numpy()
    assert np.array_equal(env.clip[done].numpy(), env.segment_clip[seg])
    starts = env.t[done].numpy()
    assert np.all(starts >= env.segment_first[seg]) and np.all(starts <= env.segment_last[seg])
    host = ImitationVecEnv(cfg, 1, tracking_motions())  # the same start on the numpy path
    for i in np.flatnonzero(done.numpy()):
        expected = host.reset_one(0, start_frame=int(env.t[i]), clip=int(env.clip[i]))
        np.testing.assert_allclose(env.physics.qpos[i].numpy(), host.physics.qpos[0], atol=1e-6)
        np.testing.assert_allclose(obs[i].numpy(), expected, rtol=1e-4, atol=1e-4)
    again = torch_env(cfg, None, tracking_motions())
    again.reset_done(done, seed=5)
    assert torch.equal(again.t, env.t) and torch.equal(again.clip, env.clip)  # the seed fixes the draws



def test_a_ppo_iteration_runs_on_the_device_path(tmp_path):
    """The trainer on the env's device path: rollout tensors, resets on the device, update, checkpoint."""
    cfg = PPOConfig(iterations=1, steps_per_iteration=16, num_workers=1, envs_per_worker=2, minibatch_size=8,
                    epochs=1, hidden=(16,), value_hidden=(16,), tensorboard=False)
    env_fn = BatchedEnvFn(functools.partial(torch_env, ImitationConfig(), None, None))
    trainer = PPOTrainer(cfg, env_fn, run_dir=tmp_path)
    try:
        assert trainer.sampler.runner.device == torch.device("cpu")
        metrics = trainer.iterate()
    finally:
        trainer.close()
    assert metrics["env_steps"] == 16 and np.isfinite(metrics["losses/policy_loss"])
