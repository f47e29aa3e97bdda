"""The methods of ``anima glamr eval``: each turns a :class:`Sequence`'s estimates into world motion samples.

- ``static``: the camera-frame estimates placed in the world by the *first* camera, held fixed (what one gets
  without any camera motion); hidden frames: hinge angles and camera-frame root linearly interpolated.
- ``linear``, ``last-pose``, ``convae``: that body infiller, with the root placed by the *true* cameras (a
  noise-free stand-in for the SLAM cameras of the thesis's baselines, OpenSfM, which anima does not have: an
  optimistic baseline); the camera-frame root is interpolated across hidden frames.
- ``glamr``: the CVAE infiller, the egocentric trajectory predictor, then the global optimization of cameras
  and trajectories (:mod:`anima.glamr.optimize`). It never reads the true cameras.
- ``glamr-noopt``: the same without the optimization stage (the predicted trajectory as it is).
- ``glamr-direct``: as ``glamr-noopt`` with the direct 6-DoF trajectory predictor (ablation).

A result holds ``N`` samples: sample 0 uses the latent means (deterministic), samples 1.. draw latents from
the learned priors; the baselines repeat their single answer. ``glamr`` optimizes sample 0 only (the metrics
that depend on the root path use sample 0; the best-of-N PA-MPJPE is root-free), samples 1.. keep their
predicted trajectories.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import torch

from anima.errors import CheckpointError
from anima.glamr.benchmark import Sequence
from anima.glamr.config import METHODS, OptimConfig
from anima.glamr.geometry import ego_to_global
from anima.glamr.infill import (
    ConvAE,
    ConvAEArch,
    InfillerArch,
    InfillerCVAE,
    WindowSpec,
    last_pose_infill,
    linear_infill,
    sliding_infill,
)
from anima.glamr.optimize import KEYPOINT_MIN_CONF, Problem, initial_cameras, optimize, stack_problems
from anima.glamr.train import FORMAT, PoseStats
from anima.glamr.trajectory import TrajArch, TrajectoryCVAE, to_world
from anima.motion.rotations import matrix_to_quat, quat_continuous, quat_mul, quat_normalize, quat_to_matrix

NETWORKS = {"infiller": (InfillerCVAE, InfillerArch), "convae": (ConvAE, ConvAEArch),
            "traj_ego": (TrajectoryCVAE, TrajArch), "traj_global": (TrajectoryCVAE, TrajArch)}


def shipped_run() -> Path:
    from anima.paths import PRETRAINED

    return PRETRAINED / "glamr"


@dataclasses.dataclass
class Models:
    """The trained networks of a run (any may be missing) and the hinge-angle statistics they use."""

    stats: PoseStats
    nets: dict[str, torch.nn.Module]

    def get(self, name: str, where: str | Path = "") -> torch.nn.Module:
        if name not in self.nets:
            raise CheckpointError(f"{where or 'run'}: no trained {name} network ({name}.pt); run `anima glamr train`")
        return self.nets[name]

    @classmethod
    def load(cls, run: str | Path | None = None) -> Models:
        from anima.checkpoint import load_checkpoint

        run = Path(run) if run else shipped_run()
        nets, stats = {}, None
        for name, (net_cls, arch_cls) in NETWORKS.items():
            path = run / f"{name}.pt"
            if not path.is_file():
                continue
            ck = load_checkpoint(path)
            if ck.get("format") != FORMAT or ck.get("model") != name:
                raise CheckpointError(f"{path}: not an anima glamr {name} checkpoint")
            arch = arch_cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in ck["arch"].items()})
            net = net_cls(arch)
            net.load_state_dict({k: v.float() for k, v in ck["best_state"].items()})
            nets[name] = net.eval()
            stats = PoseStats(np.asarray(ck["stats"]["mean"]), np.asarray(ck["stats"]["std"]))
        if stats is None:
            raise CheckpointError(f"{run}: no glamr checkpoints (*.pt); run `anima glamr train`")
        return cls(stats, nets)


@dataclasses.dataclass
class Result:
    """World motion samples: root ``[N, T, 3]``, quaternions ``[N, T, 4]``, hinge angles ``[N, T, D]``."""

    root_pos: np.ndarray
    root_quat: np.ndarray
    angles: np.ndarray
    info: dict[str, Any] = dataclasses.field(default_factory=dict)


# ------------------------------------------------------------------------------------------- helpers
def interpolate_root(pos: np.ndarray, quat: np.ndarray, visible: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame root across hidden frames: positions linearly, rotations by normalized linear blend of
    sign-aligned quaternions (close to slerp for the short gaps it matters on); ends held."""
    q = quat.copy()
    q[visible] = quat_continuous(quat[visible])
    return linear_infill(pos, visible), quat_normalize(linear_infill(q, visible))


def to_world_frame(pos: np.ndarray, quat: np.ndarray, cam_rot: np.ndarray, cam_trans: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame root poses -> world: ``p_w = R^T (p_c - t)``, ``q_w = q(R^T) q_c``."""
    rt = np.swapaxes(cam_rot, -1, -2)
    return np.einsum("tij,tj->ti", rt, pos - cam_trans), quat_normalize(quat_mul(matrix_to_quat(rt), quat))


def infill_samples(seq: Sequence, models: Models | None, method: str, samples: int, seed: int) -> np.ndarray:
    """Hinge angles ``[N, T, D]``: estimates on visible frames, the infiller's answer on hidden ones."""
    est, vis = seq["est_angles"].astype(np.float64), seq["visible"]
    if method in ("linear", "static"):
        return np.repeat(linear_infill(est, vis)[None], samples, axis=0)
    if method == "last-pose":
        return np.repeat(last_pose_infill(est, vis)[None], samples, axis=0)
    stats = models.stats
    norm = np.nan_to_num(stats.normalize(est))
    spec = WindowSpec()
    if method == "convae":
        net = models.get("convae")

        def predict(win: np.ndarray, known: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                return net(torch.from_numpy(win), torch.from_numpy(known)).numpy()

        filled = stats.denormalize(sliding_infill(norm, vis, spec, predict))
        return np.repeat(filled[None], samples, axis=0)
    net = models.get("infiller")
    gen = torch.Generator().manual_seed(seed)
    out = []
    for k in range(samples):
        def predict(win: np.ndarray, known: np.ndarray, k: int = k) -> np.ndarray:
            return net.sample(torch.from_numpy(win), torch.from_numpy(known), generator=gen, mean=k == 0).numpy()

        out.append(stats.denormalize(sliding_infill(norm, vis, spec, predict)))
    return np.stack(out)


def root_frame_joints(seq: Sequence, angles: np.ndarray) -> np.ndarray:
    """Evaluation joints ``[N, T, 17, 3]`` in the root frame (root at the origin, identity rotation)."""
    t = seq.num_frames
    zero, ident = np.zeros((t, 3)), np.tile([1.0, 0.0, 0.0, 0.0], (t, 1))
    return np.stack([seq.eval_joints(zero, ident, a) for a in angles])


def predict_trajectory(models: Models, angles: np.ndarray, output: str, seed: int) -> torch.Tensor:
    """Trajectory predictor outputs ``[N, T, out]`` for hinge angles ``[N, T, D]`` (sample 0: prior mean)."""
    net = models.get(f"traj_{output}")
    x = torch.from_numpy(models.stats.normalize(angles))
    gen = torch.Generator().manual_seed(seed + 1)
    rows = [net.sample(x[k : k + 1], generator=gen, mean=k == 0) for k in range(len(x))]
    return torch.cat(rows)


def _problem(seq: Sequence, local: np.ndarray, ego: torch.Tensor) -> Problem:
    """The optimization inputs of one sequence, one row per sample."""
    n = len(local)
    vis = seq["visible"]
    conf = seq["kp2d_conf"] * vis[:, None]
    est_quat = np.where(vis[:, None], seq["est_root_quat"], np.array([1.0, 0, 0, 0], dtype=np.float32))

    def rows(x: np.ndarray) -> torch.Tensor:
        x = torch.as_tensor(np.nan_to_num(np.asarray(x, dtype=np.float32)))
        return x.expand(n, *x.shape).contiguous()

    return Problem(local_joints=torch.as_tensor(local, dtype=torch.float32), ego=ego.float(), kp2d=rows(seq["kp2d"]),
                   kp_weight=rows(np.where(conf >= KEYPOINT_MIN_CONF, conf, 0.0)),
                   est_rot=rows(quat_to_matrix(est_quat)), est_pos=rows(seq["est_root_pos"]), visible=rows(vis),
                   valid=rows(np.ones(seq.num_frames)), intrinsics=rows(seq["intrinsics"]))


# ------------------------------------------------------------------------------------------- methods
def _baseline(seq: Sequence, method: str, angles: np.ndarray) -> Result:
    """Camera-frame root interpolated across hidden frames, placed by the true (or the first) camera."""
    vis, t, n = seq["visible"], seq.num_frames, len(angles)
    pos_c, quat_c = interpolate_root(seq["est_root_pos"].astype(np.float64), seq["est_root_quat"].astype(np.float64),
                                     vis)
    cam_rot, cam_trans = seq["cam_rot"].astype(np.float64), seq["cam_trans"].astype(np.float64)
    if method == "static":
        cam_rot, cam_trans = np.repeat(cam_rot[:1], t, 0), np.repeat(cam_trans[:1], t, 0)
    pos, quat = to_world_frame(pos_c, quat_c, cam_rot, cam_trans)
    return Result(np.repeat(pos[None], n, 0), np.repeat(quat[None], n, 0), angles)


def _trajectory_result(pred: torch.Tensor, output: str, angles: np.ndarray, info: dict[str, Any]) -> Result:
    pos, rot = to_world(pred.double(), output)
    return Result(pos.numpy(), matrix_to_quat(rot.numpy()), angles, info)


def run_methods(seqs: list[Sequence], method: str, models: Models | None, samples: int = 1, seed: int = 0,
                optim: OptimConfig | None = None, progress: bool = False) -> list[Result]:
    """World motion samples of one method on each sequence (module docstring). ``glamr`` optimizes all
    sequences and samples in one padded batch (rows are independent, see :mod:`anima.glamr.optimize`)."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; valid: {', '.join(METHODS)}")
    for seq in seqs:
        if not seq["visible"].any():
            raise ValueError(f"{seq.name}: no visible frame")
    base = "infiller" if method.startswith("glamr") else method
    angles = [infill_samples(seq, models, base, samples, seed) for seq in seqs]
    if not method.startswith("glamr"):
        return [_baseline(seq, method, a) for seq, a in zip(seqs, angles, strict=True)]
    output = "global" if method == "glamr-direct" else "ego"
    preds = [predict_trajectory(models, a, output, seed) for a in angles]
    if method != "glamr":
        return [_trajectory_result(p, output, a, {}) for p, a in zip(preds, angles, strict=True)]
    return optimize_trajectories(seqs, angles, preds, optim or OptimConfig(), progress)


def optimize_trajectories(seqs: list[Sequence], angles: list[np.ndarray], preds: list[torch.Tensor],
                          optim: OptimConfig, progress: bool = False) -> list[Result]:
    """Stage IV for every sequence in one padded batch: hinge angles ``[N, T, D]`` and predicted egocentric
    trajectories ``[N, T, 11]`` per sequence; sample 0 is optimized, the others keep their trajectories."""
    problems, rots, transes = [], [], []
    for seq, a, pred in zip(seqs, angles, preds, strict=True):  # sample 0 only: see the module docstring
        problems.append(_problem(seq, root_frame_joints(seq, a[:1]), pred[:1]))
        pos0, rot0 = ego_to_global(pred[0].double())
        rot, trans = initial_cameras(pos0.numpy(), rot0.numpy(), seq["est_root_pos"], seq["est_root_quat"],
                                     seq["visible"])
        rots.append(rot)
        transes.append(trans)
    batch = stack_problems(problems)
    t_max = batch.valid.shape[1]
    pad = lambda x: np.concatenate([x, np.repeat(x[-1:], t_max - len(x), 0)])  # noqa: E731
    ego, terms = optimize(optim, batch, np.stack([pad(r) for r in rots]), np.stack([pad(t) for t in transes]),
                          progress)
    out = []
    for row, (seq, a, pred) in enumerate(zip(seqs, angles, preds, strict=True)):
        pred = pred.clone()
        pred[0] = ego[row, : seq.num_frames]
        out.append(_trajectory_result(pred, "ego", a, terms))
    return out


def run_method(seq: Sequence, method: str, models: Models | None, samples: int = 1, seed: int = 0,
               optim: OptimConfig | None = None, progress: bool = False) -> Result:
    """:func:`run_methods` on one sequence."""
    return run_methods([seq], method, models, samples, seed, optim, progress)[0]
