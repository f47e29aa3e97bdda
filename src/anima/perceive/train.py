"""``anima perceive train --model kinematic``: KinPose on HumanEva-I ``Train`` plus CMU virtual views.

**Data.** Every training view is one (sequence, camera): the HumanEva train heads (the validation tails
are carved off, :mod:`anima.perceive.humaneva`) seen by their 3 recovered cameras, and ``cfg.cmu_views``
virtual cameras per CMU training clip (:mod:`anima.perceive.virtual`; CMU's ``splits/train.txt`` only).
A step draws ``cfg.batch_size`` windows, a fraction ``cfg.cmu_fraction`` of them from the CMU views, each
view weighted by its number of windows; a window supervises ``cfg.outputs_per_window`` consecutive output
frames and sees the ``RF - 1`` frames before them (the first frame repeated before a sequence's start, as
at inference). A fraction ``cfg.noisy_fraction`` of the windows get the detector corruption
(:mod:`anima.perceive.corruption`, training draws), the rest clean keypoints of confidence 1.
The loss is the mean joint distance (m) of the root-relative camera-frame joints.

**Validation and checkpoints.** Every ``cfg.steps_per_round`` steps: the root-relative MPJPE (mm) on the
validation tails, averaged over the clean and the corrupted input (corruption seed fixed); the best weights
so far are kept. Then ``RUN/checkpoint.pt`` is written atomically (weights, best weights, optimizer, RNG
states, step, CPU seconds), so ``--resume`` continues exactly; ``RUN/log.jsonl`` gets one line per round.
The budget ``cfg.minutes`` is process CPU time of the training steps and validation.

Checkpoint payload: ``format`` (:data:`FORMAT`), ``arch``, ``best_state``, ``best_val``, ``step``,
``seconds``, ``config``, ``sole_offset_m`` (:func:`anima.perceive.evaluate.sole_offset_m` of the training
data, used by every evaluation of the model), and for resuming ``state``, ``optimizer``, ``rng``.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from anima.checkpoint import load_checkpoint, restore_rng_state, rng_state, save_checkpoint
from anima.config import config_to_dict
from anima.perceive.cameras import Camera
from anima.perceive.config import TrainConfig
from anima.perceive.corruption import CorruptionConfig, clean, corrupt, keyed_rng
from anima.perceive.humaneva import FPS, NUM_CAMERAS, PELVIS, HumanEva, Take
from anima.perceive.lifter import CausalLifter, LifterArch, input_features, lift

FORMAT = "anima.perceive.kinpose/1"
CMU_CLIPS = ("mocap", "cmu_amc_large", "splits", "train.txt")
Progress = Callable[[dict[str, Any]], None]


@dataclasses.dataclass(frozen=True)
class View:
    """One sequence seen by one camera: world joints ``[T, 15, 3]``, keypoints ``[T, 15, 2]`` (px)."""

    name: str
    camera: Camera
    joints: np.ndarray
    keypoints: np.ndarray

    @property
    def num_frames(self) -> int:
        return len(self.joints)

    def relative(self) -> np.ndarray:
        """The lifter's target: camera-frame joints minus the pelvis, ``[T, 15, 3]``."""
        cam = self.camera.to_camera(self.joints)
        return cam - cam[:, PELVIS : PELVIS + 1]


def camera_of(cameras: dict[str, Camera], take: Take, index: int) -> Camera:
    return cameras[f"{take.subject}/C{index + 1}"]


def humaneva_views(takes: list[Take], cameras: dict[str, Camera]) -> list[View]:
    return [View(f"{t.key}/C{c + 1}", camera_of(cameras, t, c), t.joints, t.keypoints[c])
            for t in takes for c in range(NUM_CAMERAS)]


def cmu_virtual_views(clips: dict[str, np.ndarray], cameras: dict[str, Camera], area_center: np.ndarray,
                      per_clip: int, seed: int) -> list[View]:
    """``per_clip`` virtual views of every clip, cameras drawn like the recovered ones (seeded per clip)."""
    from anima.perceive.virtual import CameraPrior, virtual_view

    prior = CameraPrior.from_cameras(list(cameras.values()), area_center)
    views = []
    for name, joints in clips.items():
        rng = keyed_rng(seed, f"cmu/{name}")
        for k in range(per_clip):
            camera, keypoints = virtual_view(joints.astype(np.float64), prior, rng)
            views.append(View(f"cmu/{name}/V{k}", camera, joints.astype(np.float64), keypoints))
    return views


class WindowSampler:
    """Training windows of a list of views (module docstring)."""

    def __init__(self, views: list[View], receptive_field: int, outputs: int):
        self.views = [v for v in views if v.num_frames >= outputs]
        if not self.views:
            raise ValueError(f"no training view has {outputs} frames")
        self.rf, self.outputs = receptive_field, outputs
        self.targets = [v.relative().astype(np.float32) for v in self.views]
        counts = np.array([v.num_frames - outputs + 1 for v in self.views], dtype=float)
        self.weights = counts / counts.sum()

    def window(self, i: int, start: int, noisy: bool, rng: np.random.Generator, corruption: CorruptionConfig
               ) -> tuple[np.ndarray, np.ndarray]:
        """Features ``[outputs + RF - 1, 47]`` and targets ``[outputs, 15, 3]`` of outputs ``start..``."""
        view = self.views[i]
        lo = max(0, start - self.rf + 1)
        stop = start + self.outputs
        raw = view.keypoints[lo:stop]
        kp, conf = corrupt(raw, FPS, rng, corruption) if noisy else clean(raw)
        index = np.clip(np.arange(start - self.rf + 1, stop), 0, None) - lo  # frame 0 repeated before the start
        return input_features(kp[index], conf[index], view.camera), self.targets[i][start:stop]

    def draw(self, batch: int, rng: np.random.Generator, noisy_fraction: float, corruption: CorruptionConfig
             ) -> list[tuple[np.ndarray, np.ndarray]]:
        picks = rng.choice(len(self.views), size=batch, p=self.weights)
        return [self.window(int(i), int(rng.integers(0, self.views[i].num_frames - self.outputs + 1)),
                            bool(rng.random() < noisy_fraction), rng, corruption) for i in picks]


def _stack(samples: list[tuple[np.ndarray, np.ndarray]]) -> tuple[torch.Tensor, torch.Tensor]:
    return (torch.from_numpy(np.stack([s[0] for s in samples])),
            torch.from_numpy(np.stack([s[1] for s in samples])))


def validation_inputs(views: list[View], corruption: CorruptionConfig) -> list[tuple[np.ndarray, np.ndarray]]:
    """(features, target) of every validation view, clean and corrupted (seeded by view name)."""
    out = []
    for v in views:
        for kp, conf in (clean(v.keypoints), corrupt(v.keypoints, FPS, keyed_rng(corruption.seed, v.name),
                                                     corruption)):
            out.append((input_features(kp, conf, v.camera), v.relative()))
    return out


def validation_mpjpe_mm(model: CausalLifter, inputs: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """Frame-weighted root-relative MPJPE (mm) over the validation inputs."""
    errors = [np.linalg.norm(lift(model, f) - target, axis=-1).mean(1) for f, target in inputs]
    model.train()
    return float(1000.0 * np.concatenate(errors).mean())


@dataclasses.dataclass
class TrainData:
    """Everything a run trains and validates on."""

    humaneva: WindowSampler
    cmu: WindowSampler | None
    val: list[tuple[np.ndarray, np.ndarray]]
    sole_offset_m: float  # saved with the model: FS and GP of every later evaluation use it


def build_data(cfg: TrainConfig, data: HumanEva, cameras: dict[str, Camera],
               cmu_clips: dict[str, np.ndarray] | None) -> TrainData:
    arch = arch_of(cfg)
    rf = arch.receptive_field
    cmu = None
    if cmu_clips and cfg.cmu_views > 0 and cfg.cmu_fraction > 0:
        area = np.concatenate([t.joints[:, PELVIS] for t in data.all_train_takes()]).mean(0)
        cmu = WindowSampler(cmu_virtual_views(cmu_clips, cameras, area, cfg.cmu_views, cfg.seed), rf,
                            cfg.outputs_per_window)
    from anima.perceive.evaluate import sole_offset_m

    return TrainData(WindowSampler(humaneva_views(data.train, cameras), rf, cfg.outputs_per_window), cmu,
                     validation_inputs(humaneva_views(data.val, cameras), CorruptionConfig()),
                     sole_offset_m(data.all_train_takes()))


def arch_of(cfg: TrainConfig) -> LifterArch:
    return LifterArch(tuple(cfg.widths), cfg.channels, cfg.dropout)


def _loss(model: CausalLifter, features: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return (model(features) - target).norm(dim=-1)[..., 1:].mean()  # the pelvis is 0 by construction


def train(cfg: TrainConfig, data: TrainData, out_dir: str | Path, resume: bool = False,
          progress: Progress | None = None) -> dict[str, Any]:
    """Train KinPose for ``cfg.minutes`` CPU minutes (round granularity); returns the final payload."""
    torch.manual_seed(cfg.seed)
    arch = arch_of(cfg)
    model = CausalLifter(arch)
    corruption = CorruptionConfig()

    def batch_loss(rng: np.random.Generator) -> torch.Tensor:
        n_cmu = int(rng.binomial(cfg.batch_size, cfg.cmu_fraction)) if data.cmu else 0
        samples = data.humaneva.draw(cfg.batch_size - n_cmu, rng, cfg.noisy_fraction, corruption)
        if n_cmu:
            samples += data.cmu.draw(n_cmu, rng, cfg.noisy_fraction, corruption)
        return _loss(model, *_stack(samples))

    fixed = {"format": FORMAT, "arch": dataclasses.asdict(arch), "sole_offset_m": data.sole_offset_m}
    return train_rounds(cfg, model, batch_loss, lambda: validation_mpjpe_mm(model, data.val), out_dir, fixed,
                        resume, progress)


def train_rounds(cfg: Any, model: torch.nn.Module, batch_loss: Callable[[np.random.Generator], torch.Tensor],
                 validate: Callable[[], float], out_dir: str | Path, fixed: dict[str, Any], resume: bool = False,
                 progress: Progress | None = None, train_key: str = "train_mpjpe_mm", train_scale: float = 1000.0
                 ) -> dict[str, Any]:
    """The round loop of every perceive training: Adam at ``cfg.lr`` decayed by ``cfg.lr_decay`` per round of
    ``cfg.steps_per_round`` steps (each ``batch_loss(rng)``, gradient-clipped at ``cfg.grad_clip``), then
    ``validate()`` (lower is better; the best weights are kept), a ``log.jsonl`` line and an atomic
    ``checkpoint.pt`` (``fixed`` plus the picked and current weights, optimizer, RNG states, step, CPU
    seconds), until ``cfg.minutes`` CPU minutes (or ``cfg.max_steps``). ``resume``: continue exactly."""
    from anima.atomic import atomic_write_text

    torch.set_num_threads(cfg.threads)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out_dir / "config.json", json.dumps(config_to_dict(cfg), indent=1))
    path = out_dir / "checkpoint.pt"
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    rng = np.random.default_rng(cfg.seed)
    step, seconds, best_val, best_state = 0, 0.0, float("inf"), copy.deepcopy(model.state_dict())
    if resume and path.is_file():
        ck = load_checkpoint(path)
        model.load_state_dict(ck["state"])
        opt.load_state_dict(ck["optimizer"])
        restore_rng_state(rng, ck["rng"])
        step, seconds, best_val, best_state = ck["step"], ck["seconds"], ck["best_val"], ck["best_state"]
    model.train()

    def more() -> bool:
        return seconds < 60.0 * cfg.minutes and (cfg.max_steps is None or step < cfg.max_steps)

    payload: dict[str, Any] = {}
    while more() or not payload:
        if more():
            start = time.process_time()  # CPU seconds: the budget is compute, whatever else shares the machine
            for group in opt.param_groups:
                group["lr"] = cfg.lr * cfg.lr_decay ** (step // cfg.steps_per_round)
            losses = []
            for _ in range(cfg.steps_per_round):
                loss = batch_loss(rng)
                opt.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
                opt.step()
                losses.append(loss.item())
            step += cfg.steps_per_round
            val = validate()
            seconds += time.process_time() - start
            if val < best_val:
                best_val, best_state = val, copy.deepcopy(model.state_dict())
            record = {"step": step, "seconds": round(seconds, 1), train_key: train_scale * float(np.mean(losses)),
                      "val_mpjpe_mm": val, "best_val_mpjpe_mm": best_val}
            with open(out_dir / "log.jsonl", "a") as log:
                log.write(json.dumps(record) + "\n")
            if progress:
                progress(record)
        payload = {**fixed, "best_state": best_state, "best_val": best_val, "step": step, "seconds": seconds,
                   "config": config_to_dict(cfg), "state": model.state_dict(), "optimizer": opt.state_dict(),
                   "rng": rng_state(rng)}
        save_checkpoint(path, payload)
    return payload


def export_weights(payload: dict[str, Any], path: str | Path) -> None:
    """The inference part of a run (all but the current weights, optimizer and RNG states of
    :func:`train_rounds`: the architecture, picked weights, config) as a small checkpoint at ``path``."""
    save_checkpoint(path, {k: v for k, v in payload.items() if k not in ("state", "optimizer", "rng")})
