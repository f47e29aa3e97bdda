"""``anima perceive train-refine``: the supervised pretraining of SimPoE's refinement unit (digest §5.1 f).

**Samples** (:func:`build_frames`), one per frame at the tracker's 30 Hz, exactly what ``--model tracked
--refine`` gives the unit: KinPose's world estimate of a (take, camera) view, resampled to 30 Hz, smoothed
and turned into a ``cmu08`` pose by the IK (:func:`anima.perceive.tracked.reference_pose`, not grounded),
with that frame's keypoints as :class:`anima.perceive.refine.Evidence`; both 30 Hz phases of the 60 Hz take
(frames 0, 2, ... and 1, 3, ...) are used. **Target**: the IK of the ground-truth 3D joints on the same
skeleton (its 15 points and its angles), and the ground truth itself for the validation metric.

**Inputs**: the HumanEva train heads seen by their 3 cameras, each once clean and ``cfg.noisy_draws`` times
corrupted (training draws, seeded by the view's name and the draw), as KinPose was trained; the validation
carve clean and with the evaluation's fixed corruption. The estimates and both IKs cost most of the CPU, so
the samples are cached (npz, atomic) under a key of everything they depend on: KinPose's weights, the takes'
arrays, the cameras, the corruption, the IK settings, the smoothing, the draws and the seed.

**Loss**: the mean distance (m) between the refined pose's 15 points (differentiable FK) and the target's,
plus ``cfg.angle_weight`` times the mean squared angle error (rad^2), which holds the hinges no point sees
(wrist twist, ankles) at the target's. The unit starts as the identity (its last layer zero: the
unrefined IK pose), so training can only start from the input.

**Self-consistent samples** (``cfg.synthetic_fraction`` of each batch): the real targets never reproject
exactly onto the keypoints (``cmu08``'s proportions are not the subject's), so a unit trained on them alone
may learn the dataset's corrections rather than to read the reprojection gradient. A synthetic sample takes
an estimate's own pose as the truth, its exact projection (through the sample's camera, the sample's
confidences) as the keypoints, and the pose perturbed (Gaussian, ``cfg.synthetic_angle_rad`` on every hinge,
``cfg.synthetic_root_m`` on the root) as the input.

**Validation** (the checkpoint's pick): the root-relative MPJPE (mm) of the refined points against the
ground truth on the validation carve, clean and noisy frames together (the kinematic row of the
evaluation; ``cmu08``'s proportions included). The round loop, checkpoints and ``--resume`` are
:func:`anima.perceive.train.train_rounds`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from anima.perceive.cameras import Camera
from anima.perceive.config import RefineConfig
from anima.perceive.humaneva import FPS, NUM_CAMERAS, Take
from anima.perceive.ik import HumanEvaIK, IKConfig
from anima.perceive.refine import FORMAT, RefinementUnit, unit_payload

CACHE_FORMAT = "anima.perceive.refine_frames/1"
FIELDS = ("root_pos", "root_rot", "angles", "observed", "confidence", "cam_rot", "cam_t", "target_points",
          "target_angles", "gt")


@dataclasses.dataclass(frozen=True)
class Frames:
    """Per-frame samples (module docstring), float64: the IK'd estimate (``root_pos [N, 3]``, ``root_rot
    [N, 3, 3]``, ``angles [N, D]``), the evidence (``observed [N, 15, 2]``, ``confidence [N, 15]``, the
    camera's ``cam_rot [N, 3, 3]``, ``cam_t [N, 3]``), the target (``target_points [N, 15, 3]``,
    ``target_angles [N, D]``) and the ground truth ``gt [N, 15, 3]``."""

    root_pos: np.ndarray
    root_rot: np.ndarray
    angles: np.ndarray
    observed: np.ndarray
    confidence: np.ndarray
    cam_rot: np.ndarray
    cam_t: np.ndarray
    target_points: np.ndarray
    target_angles: np.ndarray
    gt: np.ndarray

    def __len__(self) -> int:
        return len(self.angles)

    @classmethod
    def concat(cls, parts: list[Frames]) -> Frames:
        return cls(**{f: np.concatenate([getattr(p, f) for p in parts]) for f in FIELDS})

    def tensors(self) -> dict[str, torch.Tensor]:
        return {f: torch.as_tensor(getattr(self, f), dtype=torch.float64) for f in FIELDS}


def _solve(ik: HumanEvaIK, joints: list[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The IK poses of several sequences in one call (the IK is per frame, and a call costs ~0.4 CPU s
    however few its frames)."""
    cuts = np.cumsum([len(j) for j in joints])[:-1]
    return list(zip(*(np.split(a, cuts) for a in ik.solve(np.concatenate(joints))), strict=True))


def take_frames(kinpose, ik: HumanEvaIK, take: Take, variants: list[list[tuple[np.ndarray, np.ndarray]]],
                cameras: dict[str, Camera], smoothing_s: float, rate: float) -> Frames:
    """The samples of one take: ``variants[c]`` are the (60 Hz pixel keypoints ``[T, 15, 2]``, confidences)
    inputs of camera ``c``, each seen in every 30 Hz phase (module docstring)."""
    from anima.perceive.lifter import estimate_world
    from anima.perceive.refine import evidence_of
    from anima.perceive.run import resample
    from anima.perceive.tracked import smoothed_estimate
    from anima.perceive.train import camera_of

    phases = range(round(FPS / rate))
    gts = [resample(take.joints[p:], FPS, rate)[0] for p in phases]
    targets = _solve(ik, gts)
    inputs, evidence, truth = [], [], []
    for c, views in enumerate(variants):
        camera = camera_of(cameras, take, c)
        for kp, conf in views:
            estimate = estimate_world(kinpose, kp, conf, camera)
            for p in phases:
                inputs.append(smoothed_estimate(estimate[p:], FPS, rate, smoothing_s)[1])
                evidence.append(evidence_of(kp[p:], conf[p:], camera, FPS, rate))
                truth.append(p)
    parts = []
    for (root_pos, root_rot, angles), ev, p in zip(_solve(ik, inputs), evidence, truth, strict=True):
        n, (t_pos, t_rot, t_angles) = len(angles), targets[p]
        parts.append(Frames(root_pos, root_rot, angles, ev.observed, ev.confidence,
                            np.broadcast_to(ev.cam_rot, (n, 3, 3)), np.broadcast_to(ev.cam_t, (n, 3)),
                            ik.points_at(t_pos, t_rot, t_angles), t_angles, gts[p]))
    return Frames.concat(parts)


def build_frames(kinpose, takes: list[Take], cameras: dict[str, Camera], cfg: RefineConfig, rate: float,
                 validation: bool) -> Frames:
    """The samples of ``takes`` (module docstring): training draws, or (``validation``) clean plus the
    evaluation's fixed corruption."""
    from anima.humanoid import load_preset
    from anima.perceive.corruption import CorruptionConfig, clean, corrupt, keyed_rng
    from anima.perceive.evaluate import input_keypoints
    from anima.perceive.ik import HUMANOID

    ik = HumanEvaIK(load_preset(HUMANOID))
    parts = []
    for take in takes:
        variants = []
        for c in range(NUM_CAMERAS):
            if validation:
                variants.append([input_keypoints(take, c, "clean"), input_keypoints(take, c, "noisy")])
            else:
                name = f"{take.key}/C{c + 1}"
                variants.append([clean(take.keypoints[c])] + [
                    corrupt(take.keypoints[c], FPS, keyed_rng(cfg.seed, f"refine/{name}/{k}"), CorruptionConfig())
                    for k in range(cfg.noisy_draws)])
        parts.append(take_frames(kinpose, ik, take, variants, cameras, cfg.smoothing_s, rate))
    return Frames.concat(parts)


def _arrays_digest(h: Any, arrays: list[np.ndarray]) -> None:
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())


def cache_key(kinpose, train: list[Take], val: list[Take], cameras: dict[str, Camera], cfg: RefineConfig,
              rate: float) -> str:
    """SHA-256 of everything the samples depend on (module docstring)."""
    from anima.perceive.corruption import CorruptionConfig

    h = hashlib.sha256()
    settings = {"format": CACHE_FORMAT, "cameras": {k: c.to_dict() for k, c in sorted(cameras.items())},
                "corruption": dataclasses.asdict(CorruptionConfig()), "ik": dataclasses.asdict(IKConfig()),
                "smoothing_s": cfg.smoothing_s, "noisy_draws": cfg.noisy_draws, "seed": cfg.seed, "rate": rate,
                "takes": [[t.key for t in train], [t.key for t in val]]}
    h.update(json.dumps(settings, sort_keys=True, default=str).encode())
    _arrays_digest(h, [v.detach().numpy() for v in kinpose.state_dict().values()])
    _arrays_digest(h, [a for t in train + val for a in (t.joints, t.keypoints)])
    return h.hexdigest()


@dataclasses.dataclass(frozen=True)
class RefineData:
    """Training and validation samples."""

    train: Frames
    val: Frames


def load_data(kinpose, train: list[Take], val: list[Take], cameras: dict[str, Camera], cfg: RefineConfig,
              rate: float, cache: Path | None = None) -> RefineData:
    """The samples, from ``cache`` (an npz) when its key matches (:func:`cache_key`), else built and cached."""
    from anima.atomic import atomic_path

    key = cache_key(kinpose, train, val, cameras, cfg, rate)
    if cache is not None and cache.is_file():
        with np.load(cache, allow_pickle=False) as f:
            if str(f["key"]) == key:
                return RefineData(*(Frames(**{k: f[f"{part}_{k}"] for k in FIELDS}) for part in ("train", "val")))
    data = RefineData(build_frames(kinpose, train, cameras, cfg, rate, False),
                      build_frames(kinpose, val, cameras, cfg, rate, True))
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(cache) as tmp:
            np.savez(tmp, key=key, **{f"{part}_{k}": getattr(getattr(data, part), k) for part in ("train", "val")
                                      for k in FIELDS})
    return data


def refine_frames(unit: RefinementUnit, x: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """(refined points ``[N, 15, 3]``, refined angles ``[N, D]``) of a batch of samples (tensors)."""
    pos, angles = unit(x["root_pos"], x["root_rot"], x["angles"], x["observed"], x["confidence"], x["cam_rot"],
                       x["cam_t"])
    return unit.fk(pos, x["root_rot"], angles), angles


def sample_loss(unit: RefinementUnit, x: dict[str, torch.Tensor], angle_weight: float) -> torch.Tensor:
    """The training loss of a batch (module docstring)."""
    points, angles = refine_frames(unit, x)
    return ((points - x["target_points"]).norm(dim=-1).mean()
            + angle_weight * ((angles - x["target_angles"]) ** 2).mean())


def synthetic_batch(unit: RefinementUnit, x: dict[str, torch.Tensor], rng: np.random.Generator,
                    angle_rad: float, root_m: float) -> dict[str, torch.Tensor]:
    """Self-consistent samples (module docstring) made from the samples ``x`` (their estimates' poses)."""
    with torch.no_grad():
        points = unit.fk(x["root_pos"], x["root_rot"], x["angles"])
        cam = points @ x["cam_rot"].transpose(-1, -2) + x["cam_t"].unsqueeze(-2)
    noise_a = torch.from_numpy(rng.normal(0.0, angle_rad, x["angles"].shape))
    noise_r = torch.from_numpy(rng.normal(0.0, root_m, x["root_pos"].shape))
    return {**x, "observed": cam[..., :2] / cam[..., 2:3], "target_points": points, "target_angles": x["angles"],
            "angles": x["angles"] + noise_a, "root_pos": x["root_pos"] + noise_r}


def validation_mpjpe_mm(unit: RefinementUnit, x: dict[str, torch.Tensor]) -> float:
    """Root-relative MPJPE (mm) of the refined points against the ground truth over the samples ``x``."""
    from anima.metrics.pose import mpjpe_mm

    with torch.no_grad():
        points, _ = refine_frames(unit, x)
    return mpjpe_mm(points.numpy(), x["gt"].numpy())


def new_unit(cfg: RefineConfig) -> RefinementUnit:
    """A refinement unit that starts as the identity (its last layer zero), seeded by ``cfg.seed``."""
    from anima.humanoid import load_preset
    from anima.perceive.ik import HUMANOID

    torch.manual_seed(cfg.seed)
    unit = RefinementUnit(load_preset(HUMANOID), cfg.hidden, cfg.iterations)
    with torch.no_grad():
        unit.mlp[-1].weight.zero_()
        unit.mlp[-1].bias.zero_()
    return unit


def train_refiner(cfg: RefineConfig, data: RefineData, out_dir: str | Path, resume: bool = False,
                  progress=None) -> dict[str, Any]:
    """Pretrain the unit for ``cfg.minutes`` CPU minutes (module docstring); returns the final payload, which
    also holds ``val_unrefined_mm``: the validation MPJPE of the unrefined IK pose (the identity unit)."""
    from anima.perceive.train import train_rounds

    unit = new_unit(cfg)
    train_x, val_x = data.train.tensors(), data.val.tensors()
    fixed = {"format": FORMAT, "arch": unit_payload(unit), "smoothing_s": cfg.smoothing_s,
             "val_unrefined_mm": validation_mpjpe_mm(unit, val_x)}

    def batch_loss(rng: np.random.Generator) -> torch.Tensor:
        idx = torch.from_numpy(rng.integers(0, len(data.train), cfg.batch_size))
        x = {k: v[idx] for k, v in train_x.items()}
        n = round(cfg.synthetic_fraction * cfg.batch_size)
        if n:
            fake = synthetic_batch(unit, {k: v[:n] for k, v in x.items()}, rng, cfg.synthetic_angle_rad,
                                   cfg.synthetic_root_m)
            x = {k: torch.cat([fake[k], v[n:]]) for k, v in x.items()}
        return sample_loss(unit, x, cfg.angle_weight)

    return train_rounds(cfg, unit, batch_loss, lambda: validation_mpjpe_mm(unit, val_x), out_dir, fixed, resume,
                        progress, train_key="train_loss", train_scale=1.0)
