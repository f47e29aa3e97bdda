"""PoseReg, the state regressor F of thesis ch. 7 (digest §7.1.8): optical flow -> CNN -> BiLSTM -> MLP -> state.

Network (trained from scratch, no downloaded weights):

- per frame, the flow ``[2, S, S]`` divided by the training flow's std is averaged over ``pool`` x ``pool``
  pixel blocks (4: 64 px -> 16; head-camera flow is smooth, and a training step costs 0.065 instead of 0.32
  CPU s), then goes through 2 convolutions (kernel 4, stride 2; 16 and 32 channels; ReLU), an adaptive average
  pool to 4 x 4 and a linear layer: the flow feature ``psi_t`` (128). That is about 0.23 M multiply-adds per
  frame; a ResNet-18 like the thesis's needs about 75 M at 64 px.
- a bidirectional LSTM over ``psi_{1:T}`` gives ``phi_t`` (2 x 64);
- an MLP (300, 200, ReLU) maps ``phi_t`` to the normalized state ``z_t`` (:mod:`anima.ego.state`, 75 values).

Loss: ``1/T sum_t || F(V_{1:T})_t - z_t ||^2`` on states normalized by the training mean and std, Adam.
Training draws random ``window``-frame windows of the training sequences; every ``val_every``-th sequence by
name is held out for validation (the test folder is never read), the best weights on validation are kept.
Every ``steps_per_round`` steps ``RUN/posereg.pt`` is written atomically with the weights, best weights,
optimizer, RNG states, step and CPU seconds, so ``--resume`` continues exactly; ``RUN/log.jsonl`` gets a line
per round. At test time the BiLSTM runs over the whole sequence (the thesis's offline estimation).

Checkpoint payload: ``format`` "anima.ego.posereg/1", ``arch`` (size, feature, hidden), ``stats`` (state mean
and std, flow std), ``best_state``, ``best_val``, ``best_step``, ``step``, ``seconds``, ``config``; a run's
checkpoint also holds ``state``, ``optimizer``, ``rng``. The shipped weights are the best-state part only.
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from anima.checkpoint import load_checkpoint, restore_rng_state, rng_state, save_checkpoint
from anima.config import config_to_dict
from anima.ego.config import TrainConfig
from anima.ego.dataset import EgoSequence, load_folder
from anima.ego.state import ANGLES, STATE_DIM, smooth_states, state_from_qpos
from anima.errors import CheckpointError
from anima.metrics.ego import a_accl, e_pose, e_vel, mean_over_sequences
from anima.paths import PRETRAINED

FORMAT = "anima.ego.posereg/1"
CHECKPOINT = "posereg.pt"
SHIPPED = PRETRAINED / "ego" / CHECKPOINT
HAND_DOFS = ("lwrist_y", "rwrist_y")
"""Left out of every metric, as the thesis leaves out the noisy hand joints."""
Progress = Callable[[dict[str, Any]], None]


# ------------------------------------------------------------------------------------------------ model
@dataclasses.dataclass(frozen=True)
class Arch:
    size: int = 64
    feature: int = 128
    hidden: int = 64
    pool: int = 4


class PoseReg(nn.Module):
    """``forward(flow [B, T, 2, S, S]) -> states [B, T, 75]`` (normalized); :meth:`encode` is the per-frame CNN."""

    def __init__(self, arch: Arch):
        super().__init__()
        self.arch = arch
        channels = (2, 16, 32)
        layers: list[nn.Module] = [nn.AvgPool2d(arch.pool)] if arch.pool > 1 else []
        for cin, cout in itertools.pairwise(channels):
            layers += [nn.Conv2d(cin, cout, kernel_size=4, stride=2, padding=1), nn.ReLU()]
        self.cnn = nn.Sequential(*layers, nn.AdaptiveAvgPool2d(4), nn.Flatten(), nn.Linear(32 * 16, arch.feature),
                                 nn.ReLU())
        self.lstm = nn.LSTM(arch.feature, arch.hidden, batch_first=True, bidirectional=True)
        self.head = nn.Sequential(nn.Linear(2 * arch.hidden, 300), nn.ReLU(), nn.Linear(300, 200), nn.ReLU(),
                                  nn.Linear(200, STATE_DIM))

    def encode(self, flow: torch.Tensor) -> torch.Tensor:
        """Per-frame features ``psi`` ``[N, feature]`` of flows ``[N, 2, S, S]``."""
        return self.cnn(flow)

    def decode(self, psi: torch.Tensor) -> torch.Tensor:
        """Normalized states ``[B, T, 75]`` of feature sequences ``[B, T, feature]`` (BiLSTM + MLP)."""
        phi, _ = self.lstm(psi)
        return self.head(phi)

    def forward(self, flow: torch.Tensor) -> torch.Tensor:
        b, t = flow.shape[:2]
        return self.decode(self.encode(flow.reshape(b * t, *flow.shape[2:])).reshape(b, t, -1))


@dataclasses.dataclass
class Stats:
    """Normalization of the training set: state mean/std ``[75]`` and the flow std (one number, pixels)."""

    state_mean: np.ndarray
    state_std: np.ndarray
    flow_std: float

    @classmethod
    def of(cls, states: list[np.ndarray], flows: list[np.ndarray]) -> Stats:
        allz = np.concatenate(states)
        flow_std = float(np.sqrt(np.mean([np.mean(f.astype(np.float32) ** 2) for f in flows])))
        return cls(allz.mean(0), np.maximum(allz.std(0), 1e-3), max(flow_std, 1e-3))

    def to_dict(self) -> dict[str, Any]:
        return {"state_mean": self.state_mean.tolist(), "state_std": self.state_std.tolist(),
                "flow_std": self.flow_std}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Stats:
        return cls(np.array(d["state_mean"], np.float32), np.array(d["state_std"], np.float32), float(d["flow_std"]))


@dataclasses.dataclass
class Estimator:
    """A trained PoseReg with its normalization: :meth:`states` maps a flow video to world-free states."""

    net: PoseReg
    stats: Stats

    def flow_tensor(self, flow: np.ndarray) -> torch.Tensor:
        """``[T, S, S, 2]`` pixels -> ``[T, 2, S, S]`` normalized float32."""
        channels_first = np.ascontiguousarray(flow.astype(np.float32).transpose(0, 3, 1, 2))
        return torch.from_numpy(channels_first) / self.stats.flow_std

    @torch.no_grad()
    def states(self, flow: np.ndarray) -> np.ndarray:
        """Estimated states ``[T, 75]`` (:mod:`anima.ego.state` units) of a flow video ``[T, S, S, 2]``."""
        size = self.net.arch.size
        if flow.shape[1:] != (size, size, 2):
            raise ValueError(f"flow of {flow.shape[1]}x{flow.shape[2]} frames; this model takes {size}x{size}")
        self.net.eval()
        z = self.net(self.flow_tensor(flow)[None])[0].numpy()
        return z * self.stats.state_std + self.stats.state_mean


# ------------------------------------------------------------------------------------------------ data
def split_train_val(seqs: list[EgoSequence], every: int) -> tuple[list[EgoSequence], list[EgoSequence]]:
    """Every ``every``-th sequence by name (index ``every - 1``, ``2 every - 1``, ...) goes to validation."""
    ordered = sorted(seqs, key=lambda s: s.name)
    val = [s for i, s in enumerate(ordered) if i % every == every - 1]
    return [s for i, s in enumerate(ordered) if i % every != every - 1], val


class Windows:
    """Random fixed-length training windows (sequences shorter than the window are left out)."""

    def __init__(self, seqs: list[EgoSequence], length: int, est: Estimator):
        keep = [s for s in seqs if s.num_frames >= length]
        if not keep:
            raise ValueError(f"no training sequence has {length} frames")
        self.length = length
        self.flows = [est.flow_tensor(s["flow"]) for s in keep]
        self.states = [torch.from_numpy((state_from_qpos(s["qpos"], s.fps) - est.stats.state_mean)
                                        / est.stats.state_std).float() for s in keep]
        windows = np.array([s.num_frames - length + 1 for s in keep], dtype=float)
        self.weights = windows / windows.sum()

    def draw(self, rng: np.random.Generator, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        picks = rng.choice(len(self.flows), size=batch, p=self.weights)
        starts = [int(rng.integers(0, len(self.flows[i]) - self.length + 1)) for i in picks]
        flow = torch.stack([self.flows[i][s : s + self.length] for i, s in zip(picks, starts, strict=True)])
        state = torch.stack([self.states[i][s : s + self.length] for i, s in zip(picks, starts, strict=True)])
        return flow, state


@torch.no_grad()
def validation_loss(est: Estimator, seqs: list[EgoSequence]) -> float:
    """Mean over sequences of the normalized-state MSE, the BiLSTM over each whole sequence."""
    est.net.eval()
    losses = []
    for s in seqs:
        target = (state_from_qpos(s["qpos"], s.fps) - est.stats.state_mean) / est.stats.state_std
        pred = est.net(est.flow_tensor(s["flow"])[None])[0].numpy()
        losses.append(float(np.mean((pred - target) ** 2)))
    return float(np.mean(losses))


# ------------------------------------------------------------------------------------------------ train
def resume_training(path: Path, net: torch.nn.Module, optimizer: torch.optim.Optimizer,
                    rng: np.random.Generator) -> tuple[int, float, dict[str, Any]]:
    """Load a run checkpoint of an ego training loop into ``net``, ``optimizer`` and the random states;
    returns (step, CPU seconds, best {state, val, step})."""
    ckpt = load_checkpoint(path)
    net.load_state_dict(ckpt["state"])
    optimizer.load_state_dict(ckpt["optimizer"])
    restore_rng_state(rng, ckpt["rng"])
    best = {"state": ckpt["best_state"], "val": ckpt["best_val"], "step": ckpt["best_step"]}
    return ckpt["step"], ckpt["seconds"], best


def _payload(est: Estimator, cfg: TrainConfig, best: dict[str, Any], step: int, seconds: float) -> dict[str, Any]:
    return {"format": FORMAT, "arch": dataclasses.asdict(est.net.arch), "stats": est.stats.to_dict(),
            "best_state": best["state"], "best_val": best["val"], "best_step": best["step"], "step": step,
            "seconds": seconds, "config": config_to_dict(cfg)}


def train(cfg: TrainConfig, data: str | Path, out: str | Path, resume: bool = False,
          progress: Progress | None = None) -> dict[str, Any]:
    """Train PoseReg on the sequences in ``data`` into ``out`` (see the module docstring)."""
    torch.set_num_threads(cfg.threads)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps(config_to_dict(cfg)))
    train_seqs, val_seqs = split_train_val(load_folder(data), cfg.val_every)
    if not val_seqs:
        raise ValueError(f"{data}: {len(train_seqs)} sequence(s), too few to hold out every {cfg.val_every}-th")
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    size = int(train_seqs[0]["size"])
    stats = Stats.of([state_from_qpos(s["qpos"], s.fps) for s in train_seqs], [s["flow"] for s in train_seqs])
    est = Estimator(PoseReg(Arch(size, cfg.feature, cfg.hidden, cfg.pool)), stats)
    optimizer = torch.optim.Adam(est.net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    step, seconds = 0, 0.0
    best: dict[str, Any] = {"state": copy.deepcopy(est.net.state_dict()), "val": float("inf"), "step": 0}
    if resume and (out / CHECKPOINT).is_file():
        step, seconds, best = resume_training(out / CHECKPOINT, est.net, optimizer, rng)
    windows = Windows(train_seqs, cfg.window, est)
    budget = cfg.minutes * 60.0
    while seconds < budget and (cfg.max_steps is None or step < cfg.max_steps):
        start = time.process_time()
        train_loss = _round(est, optimizer, windows, rng, cfg, step)
        step += min(cfg.steps_per_round, cfg.max_steps - step) if cfg.max_steps is not None else cfg.steps_per_round
        val = validation_loss(est, val_seqs)
        seconds += time.process_time() - start
        if val < best["val"]:
            best = {"state": copy.deepcopy(est.net.state_dict()), "val": val, "step": step}
        payload = {**_payload(est, cfg, best, step, seconds), "state": est.net.state_dict(),
                   "optimizer": optimizer.state_dict(), "rng": rng_state(rng)}
        save_checkpoint(out / CHECKPOINT, payload)
        record = {"step": step, "train_loss": train_loss, "val_loss": val, "best_val": best["val"],
                  "seconds": seconds}
        with open(out / "log.jsonl", "a") as f:
            f.write(json.dumps(record) + "\n")
        if progress:
            progress(record)
    return _payload(est, cfg, best, step, seconds)


def _round(est: Estimator, optimizer: torch.optim.Optimizer, windows: Windows, rng: np.random.Generator,
           cfg: TrainConfig, step: int) -> float:
    """``steps_per_round`` optimizer steps (fewer at ``max_steps``); the mean training loss."""
    est.net.train()
    count = cfg.steps_per_round if cfg.max_steps is None else min(cfg.steps_per_round, cfg.max_steps - step)
    losses = []
    for _ in range(count):
        flow, target = windows.draw(rng, cfg.batch_size)
        loss = torch.mean((est.net(flow) - target) ** 2)
        optimizer.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(est.net.parameters(), cfg.grad_clip)
        optimizer.step()
        losses.append(loss.item())
    return float(np.mean(losses))


# ------------------------------------------------------------------------------------------------ use
def load_model(run: str | Path | None = None) -> Estimator:
    """The best weights of a run directory or checkpoint file; ``None`` loads the shipped weights."""
    path = SHIPPED if run is None else Path(run)
    path = path / CHECKPOINT if path.is_dir() else path
    ckpt = load_checkpoint(path)
    if ckpt.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a PoseReg checkpoint (format {ckpt.get('format')!r})")
    net = PoseReg(Arch(**ckpt["arch"]))
    net.load_state_dict({k: v.float() for k, v in ckpt["best_state"].items()})
    net.eval()
    return Estimator(net, Stats.from_dict(ckpt["stats"]))


def metric_dofs() -> np.ndarray:
    """Indices into the 32 hinge angles that the metrics use (all but :data:`HAND_DOFS`)."""
    from anima.humanoid import load_preset

    names = load_preset("cmu08").dof_names
    return np.array([i for i, n in enumerate(names) if n not in HAND_DOFS])


def sequence_metrics(pred_angles: np.ndarray, gt_angles: np.ndarray, fps: float) -> dict[str, float]:
    """e_pose, e_vel, a_accl of one sequence (angles ``[T, 32]``, hands left out)."""
    keep = metric_dofs()
    pred, gt = pred_angles[:, keep], gt_angles[:, keep]
    return {"e_pose": e_pose(pred, gt), "e_vel": e_vel(pred, gt, fps), "a_accl": a_accl(pred, fps),
            "a_accl_gt": a_accl(gt, fps)}


def evaluate(est: Estimator, seqs: list[EgoSequence], method: str = "posereg", smooth: float = 0.0) -> dict[str, Any]:
    """Per-sequence and mean metrics; ``method`` "posereg" (its states filtered over time by a Gaussian of std
    ``smooth`` frames, 0: raw) or "mean-pose" (the training mean angles at every frame: the score of a regressor
    that ignores the video)."""
    per_sequence = {}
    for s in seqs:
        if method == "mean-pose":
            pred = np.broadcast_to(est.stats.state_mean[ANGLES], (s.num_frames, ANGLES.stop - ANGLES.start))
        else:
            pred = smooth_states(est.states(s["flow"]), smooth)[:, ANGLES]
        per_sequence[s.name] = sequence_metrics(pred, s["qpos"][:, 7:], s.fps)
    return {"metrics": mean_over_sequences(per_sequence.values()), "per_sequence": per_sequence,
            "sequences": len(seqs), "frames": int(sum(s.num_frames for s in seqs))}
