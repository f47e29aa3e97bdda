"""The control policy trained in the dual-policy loop (thesis Algorithm ``alg:dpc``): the universal tracker
fine-tuned with PPO on kappa's own segments, ``n = 5`` per episode, so it learns the seams between
segments and the recovery from its own drift.

:class:`DualLoopEnv` (a :class:`anima.rl.rollout.BatchedEnvFn` env) wraps one
:class:`~anima.sim.imitation.ImitationVecEnv` whose library holds one slot of ``FUTURE + 1`` frames per
world. At a reset, world ``i`` draws a ``PAST + 1``-frame window of a training clip (its past), kappa
proposes the next ``FUTURE`` frames from it, and the slot becomes ``[last past frame, 60 generated]``
with the humanoid on its first frame. When the world reaches the slot's last frame (the env's
``clip_end``), kappa proposes again from the world's last ``PAST + 1`` *simulated* frames; the slot
becomes ``[current simulated frame, 60 generated]`` and the humanoid goes on from its simulated position
and velocity (as endless synthesis does, :mod:`anima.synthesize.endless`). After ``segments`` segments
the episode is truncated (bootstrapped: the motion would go on); a fall ends it as the env does. Worlds
that reach a seam at the same step share one kappa call; each world draws its latents from its own
generator (seeded at its seeded resets), so a rollout does not depend on which worlds share a call.

The tracking observation sees 15 frames ahead; near a seam the frames past the slot's end are its last
frame (the env clamps them), exactly what the tracker sees on the 61-frame motions of endless synthesis
and the tracked evaluation. :func:`train_control` is the training (``anima synthesize train-control``).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from anima.checkpoint import load_run_payload, save_checkpoint
from anima.config import config_from_dict, config_to_dict
from anima.errors import ConfigError
from anima.rl import PPOTrainer
from anima.rl.ppo import TrainResult
from anima.rl.rollout import BatchedEnvFn
from anima.sim.imitation import ImitationConfig, ImitationVecEnv
from anima.synthesize.checkpoints import Predictor
from anima.synthesize.config import ControlConfig
from anima.synthesize.data import FPS, FUTURE, PAST
from anima.synthesize.kinematic import next_segments
from anima.synthesize.physics import qpos_motion, score_followed
from anima.track.config import TrackConfig
from anima.track.follow import follow_motion
from anima.track.runs import SHIPPED, load_tracker

SLOT = FUTURE + 1  # frames of a world's slot: the state it starts from, then the generated segment
ORDER = np.arange(SLOT - PAST - 1, SLOT) % (PAST + 1)  # ring-buffer columns of frames 30..60, oldest first
CONFIG_FILE = "control.json"
BEST_FILE = "best.pt"
LOG_FILE = "log.jsonl"


class DualLoopEnv:
    """Worlds that follow kappa's segments, one library slot each (module docstring).

    ``pasts``: cmu08 qpos sequences ``[T, 7 + D]`` at 30 Hz (training clips, ``T >= PAST + 1``) whose
    ``PAST + 1``-frame windows start the episodes, drawn uniformly over all windows.
    """

    episode_info_keys = ("synth/segments",)

    def __init__(self, env_cfg: ImitationConfig, num_envs: int, predictor: Predictor, pasts: list[np.ndarray],
                 segments: int = 5):
        if env_cfg.physics != "c":
            raise ConfigError("DualLoopEnv: kappa runs on the host, so the env must be physics c (numpy)")
        if env_cfg.stable_pd:
            raise ConfigError("DualLoopEnv: stable_pd is not supported (the trackers it fine-tunes were trained "
                              "with MuJoCo's PD actuators; stable PD would change their dynamics)")
        if segments < 1:
            raise ConfigError(f"DualLoopEnv: segments must be >= 1, got {segments}")
        self.pasts = [np.asarray(p, dtype=np.float64) for p in pasts if len(p) >= PAST + 1]
        if not self.pasts:
            raise ConfigError(f"DualLoopEnv: no past of at least {PAST + 1} frames")
        windows = np.array([len(p) - PAST for p in self.pasts], dtype=np.float64)
        self.window_p = windows / windows.sum()
        self.predictor, self.segments, self.num_envs = predictor, segments, num_envs
        still = qpos_motion(np.repeat(self.pasts[0][:1], SLOT, axis=0), "placeholder")  # replaced at every reset
        self.env = ImitationVecEnv(env_cfg, num_envs, motions=[still] * num_envs)
        self.observation_space, self.action_space = self.env.observation_space, self.env.action_space
        self.worlds = np.arange(num_envs)
        self.history = np.zeros((num_envs, PAST + 1, self.env.model.nq))  # ring buffer of the last frames
        self.done_segments = np.zeros(num_envs, dtype=np.int64)
        self.rngs = [np.random.default_rng(i) for i in range(num_envs)]
        self.generators = [torch.Generator().manual_seed(i) for i in range(num_envs)]

    def reset_one(self, i: int, seed: int | None = None) -> np.ndarray:
        """World ``i`` starts on a random training window's last frame with kappa's first segment after it."""
        if seed is not None:
            self.rngs[i] = np.random.default_rng(seed)
            self.generators[i] = torch.Generator().manual_seed(seed)
        rng = self.rngs[i]
        clip = int(rng.choice(len(self.pasts), p=self.window_p)) if len(self.pasts) > 1 else 0
        first = int(rng.integers(0, len(self.pasts[clip]) - PAST))
        self.done_segments[i] = 0
        return self._begin(np.array([i]), self.pasts[clip][None, first : first + PAST + 1], None)[0]

    def _begin(self, worlds: np.ndarray, pasts: np.ndarray, states: list[tuple[np.ndarray, np.ndarray]] | None
               ) -> np.ndarray:
        """One kappa call for ``worlds``: each slot becomes ``[past[-1], generated]``, the world goes to its
        frame 0, then (``states``) back to its simulated (qpos, qvel). Returns the worlds' observations."""
        _, generated = next_segments(self.predictor, pasts, [self.generators[i] for i in worlds])
        for k, i in enumerate(worlds):
            self.env.replace_clip(int(i), qpos_motion(np.concatenate([pasts[k][-1:], generated[k]]), f"world {i}"))
            self.env.reset_one(int(i), start_frame=0, clip=int(i))
            if states is not None:
                self.env.set_state(int(i), *states[k])
        self.history[worlds, 0] = self.env.physics.qpos[worlds]
        return self.env.observe()[worlds]

    def step_batch(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        obs, reward, terminated, truncated, info = self.env.step_batch(actions)
        qpos = self.env.physics.qpos
        self.history[self.worlds, self.env.t % (PAST + 1)] = qpos
        seam = np.flatnonzero(info["clip_end"] > 0)
        if len(seam):
            self.done_segments[seam] += 1
            terminated[seam] = False  # the slot's end is a seam, not the motion's end
            truncated[seam] = self.done_segments[seam] >= self.segments
            going = seam[self.done_segments[seam] < self.segments]
            if len(going):
                states = [(qpos[i].copy(), self.env.physics.qvel[i].copy()) for i in going]
                obs[going] = self._begin(going, self.history[going][:, ORDER], states)
        info["synth/segments"] = self.done_segments.astype(np.float64)
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        self.env.close()


def training_pasts(protocol: str) -> list[np.ndarray]:
    """The cmu08 qpos at 30 Hz of every training clip of ``protocol`` (never its validation or test clips)."""
    from anima.synthesize.data import load_protocol
    from anima.synthesize.features import features_to_qpos

    data = load_protocol(protocol)
    return [features_to_qpos(c.features, c.start_pos, c.start_heading, FPS) for c in data.clips["train"]]


def validate(policy: Any, env_cfg: ImitationConfig, predictor: Predictor, windows: np.ndarray,
             samples: int) -> dict[str, float]:
    """The tracked-forecast score of ``policy`` on validation windows (``anima synthesize eval``'s ``anima``
    row, same seed 0), with ``resets_per_motion``: what the checkpoint is picked on."""
    scores = score_followed(predictor, lambda m: follow_motion(policy, env_cfg, m), windows, samples, seed=0)
    return {**scores, "resets_per_motion": scores["resets"] / scores["tracked"]}


def _better(record: dict[str, float], best: dict[str, float] | None) -> bool:
    """Fewer resets per tracked motion, then a lower FAE."""
    return best is None or (record["resets_per_motion"], record["fae"]) < (best["resets_per_motion"], best["fae"])


def track_config(cfg: ControlConfig, start: TrackConfig) -> TrackConfig:
    """The starting tracker's config with this run's PPO settings (its env and network stay)."""
    return dataclasses.replace(start, seed=cfg.seed, iterations=cfg.iterations, minutes=0.0,
                               steps_per_iteration=cfg.steps_per_iteration, num_workers=1,
                               envs_per_worker=cfg.envs, epochs=cfg.epochs, minibatch_size=cfg.minibatch_size,
                               policy_lr=cfg.policy_lr, value_lr=cfg.value_lr, torch_threads=1,
                               checkpoint_every=10**9)  # checkpoints are written after each validation


Progress = Callable[[dict[str, Any]], None]


def train_control(cfg: ControlConfig, out: str | Path, resume: bool = False, pasts: list[np.ndarray] | None = None,
                  val_windows: np.ndarray | None = None, progress: Progress | None = None) -> TrainResult:
    """Fine-tune ``cfg.tracker`` in the dual loop into ``out`` until ``cfg.iterations`` or ``cfg.minutes``
    CPU minutes of this process (summed over resumes). Every ``cfg.val_every`` iterations (and at iteration
    0, the starting tracker) the policy is scored on ``cfg.val_windows`` validation windows; the record goes
    to ``log.jsonl`` and into ``checkpoint.pt`` (written then, atomically, so ``resume`` continues exactly),
    and the best so far (:func:`_better`) to ``best.pt``, a tracker file every ``RUN`` argument reads."""
    from anima.synthesize.checkpoints import shipped_path
    from anima.synthesize.data import load_protocol
    from anima.synthesize.evaluate import spread_subset

    out = Path(out)
    torch.set_num_threads(1)
    start_cfg, policy, _ = load_tracker(cfg.tracker)
    payload, _ = load_run_payload(cfg.tracker, "checkpoint.pt", SHIPPED)
    tcfg = track_config(cfg, start_cfg)
    env_cfg = tcfg.env_config()
    predictor = Predictor.load(cfg.kappa or shipped_path(cfg.protocol, "kappa"))
    if predictor.name != "kappa" or predictor.protocol != cfg.protocol:
        raise ConfigError(f"kappa must be a {cfg.protocol} kappa model, got {predictor.protocol} {predictor.name}")
    if pasts is None or val_windows is None:
        data = load_protocol(cfg.protocol)
        pasts = training_pasts(cfg.protocol) if pasts is None else pasts
        val_windows = data.val_windows if val_windows is None else val_windows
    val_windows = spread_subset(val_windows, cfg.val_windows)
    env_fn = BatchedEnvFn(lambda n: DualLoopEnv(env_cfg, n, predictor, pasts, cfg.segments))
    if not resume:
        out.mkdir(parents=True, exist_ok=True)
        from anima.atomic import atomic_write_text

        atomic_write_text(out / CONFIG_FILE, json.dumps(config_to_dict(cfg), indent=2))
    extra = {"track": config_to_dict(tcfg), "control": config_to_dict(cfg), "val": [], "best": None,
             "cpu_seconds": 0.0}
    trainer = PPOTrainer(tcfg.ppo_config(), env_fn, policy=policy.train(), run_dir=out, resume=resume,
                         extra_state=extra)
    trainer.policy_kwargs = payload["policy_kwargs"]  # the starting tracker's network: load_tracker reads it back
    spent = trainer.extra_state["cpu_seconds"]  # of the earlier processes of this run

    def cpu_seconds() -> float:  # this process's from its start: loading and validation count
        return spent + time.process_time()

    def checkpoint(metrics: dict[str, float]) -> None:
        state = trainer.extra_state
        record = {"iteration": trainer.state.iteration, **validate(trainer.policy, env_cfg, predictor, val_windows,
                                                                   cfg.val_samples),
                  "train_return": metrics.get("charts/episode_return"),
                  "train_segments": metrics.get("synth/segments")}
        state["cpu_seconds"] = record["cpu_seconds"] = cpu_seconds()
        state["val"].append(record)
        if _better(record, state["best"]):
            state["best"] = record
            save_checkpoint(out / BEST_FILE, trainer.checkpoint_payload())
        trainer.save()
        with open(out / LOG_FILE, "a") as f:
            f.write(json.dumps(record) + "\n")
        if progress is not None:
            progress(record)

    def after_iteration(iteration: int, metrics: dict[str, float]) -> bool:
        if iteration % cfg.val_every == 0:
            checkpoint(metrics)
        return cfg.minutes is None or cpu_seconds() < 60.0 * cfg.minutes

    if trainer.state.iteration == 0 and not trainer.extra_state["val"]:
        checkpoint({})  # the starting tracker: fine-tuning must beat it on validation to be picked
    trainer.progress_fn = after_iteration
    result = trainer.train()
    if result.state.iteration % cfg.val_every:  # the last iterations since a validation: scored too
        checkpoint(result.history[-1] if result.history else {})
    return result


def load_run_config(run: str | Path) -> dict[str, Any]:
    """The :class:`ControlConfig` fields a run was started with (``--resume`` keeps them)."""
    path = Path(run) / CONFIG_FILE
    return json.loads(path.read_text()) if path.is_file() else {}


def control_config(values: dict[str, Any]) -> ControlConfig:
    return config_from_dict(ControlConfig, values)
