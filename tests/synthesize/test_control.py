"""The dual-loop training env (kappa's segments in library slots, continued from the simulated state) and
the fine-tuning run (validation-picked, exactly resumable)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from anima.checkpoint import load_checkpoint, save_checkpoint
from anima.errors import ConfigError
from anima.sim.imitation import ImitationConfig
from anima.synthesize.checkpoints import Predictor
from anima.synthesize.commands import main
from anima.synthesize.config import ControlConfig
from anima.synthesize.control import SLOT, DualLoopEnv, train_control
from anima.synthesize.data import FUTURE, PAST
from anima.synthesize.features import qpos_features, wrap_angle
from anima.synthesize.kinematic import kinematic_rollout
from anima.track.runs import SHIPPED, load_tracker
from tests.synthesize.test_features import _clip
from tests.synthesize.test_kinematic import _predictor

# no terminations: an episode ends only at its last seam, whatever a zero action does to the body
NO_FALLS = ImitationConfig(observation="tracking", phase_obs=False, contact_termination=False, max_joint_error=1e9,
                           fall_height=1e9)


class Recording(Predictor):
    """kappa that records the past features of every call (one entry per network call)."""

    def __init__(self, payload):
        super().__init__(payload)
        self.calls: list[np.ndarray] = []

    def decode(self, past, z):
        self.calls.append(np.array(past))
        return super().decode(past, z)


def _recording(scale: float = 0.3) -> Recording:
    return Recording(_predictor(decoder_scale=scale).payload)


def _qpos(motion) -> np.ndarray:
    return np.concatenate([motion.root_pos, motion.root_quat, motion.angles], axis=1)


@pytest.fixture(scope="module")
def pasts() -> list[np.ndarray]:
    return [_qpos(_clip(frames=50, seed=1)), _qpos(_clip(frames=40, yaw0=1.0, seed=2))]


def _run(env: DualLoopEnv, steps: int):
    """``steps`` zero actions; the simulated qpos of every world after each step and what each step returned."""
    zero = np.zeros((env.num_envs, env.action_space.shape[0]), np.float32)
    sim, returned = [], []
    for _ in range(steps):
        out = env.step_batch(zero)
        sim.append(env.env.physics.qpos.copy())
        returned.append(out)
    return np.array(sim), returned


def test_a_reset_starts_on_a_training_window_and_a_seam_continues_from_the_simulated_state(pasts):
    kappa = _recording()
    env = DualLoopEnv(NO_FALLS, 2, kappa, pasts, segments=3)
    kappa.calls.clear()
    for i in range(2):
        env.reset_one(i, seed=10 + i)
    first_past = kappa.calls[-1][0]  # world 1's start: a window of one of the training clips
    assert any(np.allclose(first_past, qpos_features(p[s : s + PAST + 1], 30.0), atol=1e-5)
               for p in pasts for s in range(len(p) - PAST))
    before = env.env.physics.qpos.copy()
    sim, returned = _run(env, FUTURE)
    assert len(kappa.calls) == 3  # two resets, then one call for both worlds at the seam
    seam_past = kappa.calls[-1]
    assert seam_past.shape == (2, PAST, before.shape[1] - 7 + 6)
    for i in range(2):  # kappa read the last 31 simulated frames of each world
        np.testing.assert_allclose(seam_past[i], qpos_features(sim[FUTURE - PAST - 1 :, i], 30.0), atol=1e-5)
    obs, _, terminated, truncated, info = returned[-1]
    assert not terminated.any() and not truncated.any() and np.all(info["synth/segments"] == 1)
    after = env.env.physics.qpos
    np.testing.assert_array_equal(after, sim[-1])  # the humanoid goes on from where it is, not the reference
    ref = env.env.ref
    for i in range(2):  # the new slot starts at the simulated frame (up to the grounding's height shift)
        row = env.env.ref.clip_start[i]
        np.testing.assert_allclose(ref.qpos[row, :2], after[i, :2], atol=1e-9)
        np.testing.assert_allclose(wrap_angle(ref.qpos[row, 7:] - after[i, 7:]), 0.0, atol=1e-9)
        assert env.env.t[i] == 0 and env.env.clip[i] == i
    np.testing.assert_array_equal(obs, env.env.observe())  # the observation is of the new slot's frame 0


def test_the_episode_is_truncated_after_its_last_segment(pasts):
    env = DualLoopEnv(NO_FALLS, 1, _recording(), pasts, segments=2)
    env.reset_one(0, seed=3)
    _, returned = _run(env, 2 * FUTURE)
    ends = [(t, bool(r[2][0]), bool(r[3][0])) for t, r in enumerate(returned, 1) if r[2][0] or r[3][0]]
    assert ends == [(2 * FUTURE, False, True)]  # no end at the first seam; the second is a time limit
    assert returned[-1][4]["synth/segments"][0] == 2


def test_a_worlds_segments_do_not_depend_on_the_worlds_sharing_its_kappa_calls(pasts):
    alone = DualLoopEnv(NO_FALLS, 1, _recording(), pasts)
    shared = DualLoopEnv(NO_FALLS, 3, _recording(), pasts)
    alone.reset_one(0, seed=7)
    for i, seed in enumerate((7, 8, 9)):
        shared.reset_one(i, seed=seed)
    _run(alone, FUTURE)
    _run(shared, FUTURE)
    rows = slice(0, SLOT)
    a, b = shared.env.ref.qpos[rows], alone.env.ref.qpos[rows]
    np.testing.assert_allclose(a[:, :7], b[:, :7], atol=1e-4)  # float32 kernels differ with the batch size
    np.testing.assert_allclose(np.abs(wrap_angle(a[:, 7:] - b[:, 7:])), 0.0, atol=1e-4)  # a wrap may flip: 2 pi off
    other = slice(int(shared.env.ref.clip_start[1]), int(shared.env.ref.clip_start[1]) + SLOT)
    assert np.abs(shared.env.ref.qpos[other, 7:] - alone.env.ref.qpos[rows, 7:]).max() > 1e-3


def test_a_fall_ends_the_episode_as_the_env_does(pasts):
    falls = ImitationConfig(observation="tracking", phase_obs=False)
    env = DualLoopEnv(falls, 1, _recording(), pasts)
    env.reset_one(0, seed=0)
    _, returned = _run(env, 5 * FUTURE)
    first = next(t for t, r in enumerate(returned) if r[2][0] or r[3][0])
    assert returned[first][2][0] and returned[first][4]["track/failed"][0] == 1.0  # a zero action falls


def test_bad_settings_are_refused_before_any_work(pasts, tmp_path, capsys):
    with pytest.raises(ConfigError, match="physics c"):
        DualLoopEnv(dataclasses.replace(NO_FALLS, physics="warp"), 1, _recording(), pasts)
    with pytest.raises(ConfigError, match="stable_pd"):
        DualLoopEnv(dataclasses.replace(NO_FALLS, stable_pd=True), 1, _recording(), pasts)
    with pytest.raises(ConfigError, match="no past"):
        DualLoopEnv(NO_FALLS, 1, _recording(), [p[:PAST] for p in pasts])
    assert main(["train-control", "--out", str(tmp_path / "run"), "--steps-per-iteration", "1000"]) == 1
    assert "cannot hold one episode" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory, pasts):
    """A kappa file, validation windows (kappa's own rollout: no data needed) and a small PPO setting."""
    if not (SHIPPED / "tracker.pt").is_file():
        pytest.skip("no shipped tracker")
    folder = tmp_path_factory.mktemp("control")
    kappa = _predictor(decoder_scale=0.3)
    save_checkpoint(folder / "kappa.pt", kappa.payload)
    start = pasts[0][: PAST + 1]
    rolled = np.concatenate([start, kinematic_rollout(kappa, start, segments=1, seed=3)])
    windows = qpos_features(rolled, 30.0)[None, : PAST + FUTURE]
    cfg = ControlConfig(kappa=str(folder / "kappa.pt"), segments=1, steps_per_iteration=128, envs=2, epochs=1,
                        minibatch_size=64, val_every=1, val_windows=1, val_samples=1, iterations=2)
    return folder, cfg, windows


def _train(tiny_run, pasts, out, iterations, resume=False):
    folder, cfg, windows = tiny_run
    cfg = dataclasses.replace(cfg, iterations=iterations)
    return train_control(cfg, folder / out, resume=resume, pasts=pasts, val_windows=windows)


def test_resume_continues_exactly_and_the_best_validation_record_is_picked(tiny_run, pasts):
    straight = _train(tiny_run, pasts, "straight", 2)
    _train(tiny_run, pasts, "resumed", 1)
    resumed = _train(tiny_run, pasts, "resumed", 2, resume=True)
    assert resumed.state.iteration == straight.state.iteration == 2
    for key, value in straight.policy.state_dict().items():
        torch.testing.assert_close(resumed.policy.state_dict()[key], value, rtol=0, atol=0, msg=key)
    folder = tiny_run[0]
    runs = [load_checkpoint(folder / name / "checkpoint.pt")["extra"] for name in ("straight", "resumed")]
    drop = ("cpu_seconds",)
    assert [{k: v for k, v in r.items() if k not in drop} for r in runs[0]["val"]] == \
        [{k: v for k, v in r.items() if k not in drop} for r in runs[1]["val"]]
    assert [r["iteration"] for r in runs[0]["val"]] == [0, 1, 2]  # iteration 0: the starting tracker
    best = min(runs[0]["val"], key=lambda r: (r["resets_per_motion"], r["fae"]))
    assert runs[0]["best"] == best
    _, picked, _ = load_tracker(folder / "straight" / "best.pt")  # a tracker file every RUN argument reads
    assert picked.state_dict().keys() == straight.policy.state_dict().keys()


def test_the_synthesis_commands_default_to_a_shipped_fine_tuned_tracker(tmp_path, monkeypatch):
    from anima.synthesize import checkpoints

    shipped = tmp_path / "mix_control.pt"
    monkeypatch.setattr(checkpoints, "shipped_path", lambda protocol, model: tmp_path / f"{protocol}_{model}.pt")
    assert checkpoints.default_tracker("mix") == "tracker"  # none shipped: the universal tracker
    shipped.write_bytes(b"")
    assert checkpoints.default_tracker("mix") == str(shipped)
    assert checkpoints.default_tracker("cross") == "tracker"  # another protocol's is not used
    assert checkpoints.default_tracker("mix", "runs/x") == "runs/x"  # a given tracker wins
