"""SimPoE's kinematic refinement unit (digest §5.1 f): reprojection-gradient features through a differentiable
forward kinematics, in torch. Pretrained with a supervised loss (:mod:`anima.perceive.refine_train`) and used
by ``--model tracked --refine`` (:mod:`anima.perceive.tracked`) on the IK of the smoothed KinPose estimate.

**Forward kinematics** (:class:`TorchKinematics`): the ``cmu08`` skeleton posed by a root position, a root
rotation matrix and the hinge angles gives the 15 HumanEva points of :class:`anima.perceive.ik.HumanEvaIK`
(the same joint map, the same numbers as its numpy forward kinematics).

**One iteration** (:meth:`RefinementUnit.forward`, ``n`` of them, shared weights): the points ``X = FK(q)``,
the confidence-weighted reprojection loss ``L = sum_j c_j ||pi(X_j) - x_j||^2`` in normalized image
coordinates (pixels divided by the focal length, so ``L`` is about the same size for every camera), its
gradient ``z = dL/dX`` (``[15, 3]``, by autograd, detached: a feature, never minimized) rotated into the
root's frame, and ``delta q = U([z, q, c]) - U([0, q, c])``: an MLP ``U`` over the gradient, the current
angles and the confidences, minus its value at ``z = 0``, so that a pose that already reprojects exactly
is left as it is. ``delta q`` moves the hinge angles and the root position (root frame).

**On a sequence** (:func:`refine_sequence`): every frame is refined on its own (its pose and its keypoints
only: causal), all frames in one batch; the angles are then clipped to the humanoid's joint limits, as the
IK clips them. The keypoints are given as :class:`Evidence`: undistorted normalized coordinates
(:meth:`anima.perceive.cameras.Camera.normalized`), so the unit's pinhole projection fits a distorting camera.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch
from torch import nn

from anima.motion.rotations import quat_to_matrix
from anima.motion.skeleton import Skeleton
from anima.perceive.humaneva import NUM_JOINTS

FORMAT = "anima.perceive.refine/1"
AXES = {"x": 0, "y": 1, "z": 2}
GRADIENT_SCALE = 100.0  # z is ~1e-2 in normalized coordinates: bring it to the MLP's unit range


def _axis_patterns(axes: list[int]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(fixed, cos, sin)`` ``[D, 3, 3]`` for rotations about coordinate axes ``axes``: the rotation by
    ``theta`` about ``axes[k]`` is ``fixed[k] + cos(theta) cos[k] + sin(theta) sin[k]`` (entries 0, 1 or -1,
    so every entry is exactly 1, 0, cos or +-sin). All of a pose's DoF rotations are then three array
    operations instead of a handful of small ones per DoF, which is what a frame streamed alone costs."""
    fixed, cos, sin = (torch.zeros(len(axes), 3, 3, dtype=torch.float64) for _ in range(3))
    for k, axis in enumerate(axes):
        i, j = (axis + 1) % 3, (axis + 2) % 3  # cyclic order: the right-handed sign of every axis (y included)
        fixed[k, axis, axis] = 1.0
        cos[k, i, i] = cos[k, j, j] = 1.0
        sin[k, i, j], sin[k, j, i] = -1.0, 1.0
    return fixed, cos, sin


class TorchKinematics(nn.Module):
    """Differentiable forward kinematics of a skeleton to the 15 HumanEva points (module docstring)."""

    def __init__(self, skeleton: Skeleton):
        super().__init__()
        from anima.perceive.ik import anchors_of

        self.skeleton = skeleton
        self.parents = [j.parent for j in skeleton.joints]
        self.slices = skeleton.dof_slices
        fixed, cos, sin = _axis_patterns([AXES[a] for j in skeleton.joints for a in j.dof_axes])
        for name, pattern in (("axis_fixed", fixed), ("axis_cos", cos), ("axis_sin", sin)):
            self.register_buffer(name, pattern, persistent=False)  # derived from the skeleton: not in a checkpoint
        self.register_buffer("offsets", torch.as_tensor(skeleton.offsets, dtype=torch.float64))
        self.register_buffer("rest", torch.as_tensor(quat_to_matrix(skeleton.rest_quats), dtype=torch.float64))
        anchors = anchors_of(skeleton)
        self.anchor_joints = [skeleton.index(a.joint) for a in anchors]
        self.register_buffer("anchor_offsets", torch.as_tensor(np.stack([a.offset for a in anchors]),
                                                               dtype=torch.float64))

    def forward(self, root_pos: torch.Tensor, root_rot: torch.Tensor, angles: torch.Tensor) -> torch.Tensor:
        """Points ``[B, 15, 3]`` of root positions ``[B, 3]``, rotations ``[B, 3, 3]`` and angles ``[B, D]``."""
        pos: list[torch.Tensor] = []
        rot: list[torch.Tensor] = []
        c, s = torch.cos(angles)[..., None, None], torch.sin(angles)[..., None, None]
        dof_rot = self.axis_fixed + c * self.axis_cos + s * self.axis_sin  # [B, D, 3, 3]
        for i, p in enumerate(self.parents):
            if p < 0:
                pos.append(root_pos)
                rot.append(root_rot @ self.rest[i])
                continue
            pos.append(pos[p] + (rot[p] @ self.offsets[i][:, None])[..., 0])
            frame = rot[p] @ self.rest[i]
            for k in range(self.slices[i].start, self.slices[i].stop):
                frame = frame @ dof_rot[:, k]
            rot.append(frame)
        return torch.stack([pos[j] + (rot[j] @ self.anchor_offsets[k][:, None])[..., 0]
                            for k, j in enumerate(self.anchor_joints)], dim=1)


def reprojection_loss(points: torch.Tensor, observed: torch.Tensor, confidence: torch.Tensor,
                      cam_rot: torch.Tensor, cam_t: torch.Tensor) -> torch.Tensor:
    """``[B]``: ``sum_j c_j ||pi(X_j) - x_j||^2`` of world points ``[B, 15, 3]`` against keypoints ``[B, 15, 2]``
    in normalized image coordinates (``(u - cx) / fx``, ``(v - cy) / fy``), for a world-to-camera rotation
    ``[3, 3]`` and translation ``[3]`` (or one per item, ``[B, 3, 3]`` and ``[B, 3]``)."""
    cam = points @ cam_rot.transpose(-1, -2) + cam_t.unsqueeze(-2)
    projected = cam[..., :2] / cam[..., 2:3]
    return (confidence * ((projected - observed) ** 2).sum(-1)).sum(-1)


def reprojection_gradient(points: torch.Tensor, observed: torch.Tensor, confidence: torch.Tensor,
                          cam_rot: torch.Tensor, cam_t: torch.Tensor) -> torch.Tensor:
    """``dL/dX`` ``[B, 15, 3]`` of :func:`reprojection_loss` (detached: a feature)."""
    with torch.enable_grad():
        x = points.detach().requires_grad_(True)
        loss = reprojection_loss(x, observed, confidence, cam_rot, cam_t).sum()
        (grad,) = torch.autograd.grad(loss, x)
    return grad


class RefinementUnit(nn.Module):
    """``n`` shared-weight iterations of reprojection-gradient refinement (module docstring)."""

    def __init__(self, skeleton: Skeleton, hidden: int = 256, iterations: int = 5):
        super().__init__()
        self.hidden = hidden
        self.fk = TorchKinematics(skeleton)
        self.iterations = iterations
        d = skeleton.num_dofs
        self.mlp = nn.Sequential(nn.Linear(3 * NUM_JOINTS + d + NUM_JOINTS, hidden), nn.Tanh(),
                                 nn.Linear(hidden, hidden), nn.Tanh(), nn.Linear(hidden, d + 3)).double()

    def on_skeleton(self, skeleton: Skeleton) -> RefinementUnit:
        """The same unit (its MLP shared, not copied) with the forward kinematics of ``skeleton``: the same
        humanoid with other segment lengths (:func:`anima.humanoid.scale_segments`), same DoFs."""
        if skeleton.num_dofs != self.fk.skeleton.num_dofs:
            raise ValueError(f"on_skeleton: {skeleton.num_dofs} DoFs, the unit has {self.fk.skeleton.num_dofs}")
        unit = RefinementUnit(skeleton, self.hidden, self.iterations)
        unit.mlp = self.mlp
        return unit.train(self.training)

    def step(self, z_root: torch.Tensor, angles: torch.Tensor, confidence: torch.Tensor) -> torch.Tensor:
        """``delta q`` ``[B, D + 3]`` (angles, then the root position in the root frame)."""
        features = torch.cat([GRADIENT_SCALE * z_root.flatten(1), angles, confidence], dim=1)
        at_zero = torch.cat([torch.zeros_like(z_root.flatten(1)), angles, confidence], dim=1)
        return self.mlp(features) - self.mlp(at_zero)

    def forward(self, root_pos: torch.Tensor, root_rot: torch.Tensor, angles: torch.Tensor,
                observed: torch.Tensor, confidence: torch.Tensor, cam_rot: torch.Tensor, cam_t: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor]:
        """(refined root position ``[B, 3]``, refined angles ``[B, D]``); the root rotation is kept."""
        d = angles.shape[1]
        for _ in range(self.iterations):
            z = reprojection_gradient(self.fk(root_pos, root_rot, angles), observed, confidence, cam_rot, cam_t)
            z_root = z @ root_rot  # rows: root_rot^T z per point
            delta = self.step(z_root, angles, confidence)
            angles = angles + delta[:, :d]
            root_pos = root_pos + (root_rot @ delta[:, d:, None])[..., 0]
        return root_pos, angles


@dataclasses.dataclass(frozen=True)
class Evidence:
    """What the refinement reads of a sequence's input, per frame: the keypoints in undistorted normalized
    coordinates ``[T, 15, 2]``, their confidences ``[T, 15]``, and the world-to-camera ``R [3, 3]``, ``t [3]``."""

    observed: np.ndarray
    confidence: np.ndarray
    cam_rot: np.ndarray
    cam_t: np.ndarray


def evidence_of(keypoints: np.ndarray, confidence: np.ndarray, camera, fps: float, rate: float) -> Evidence:
    """:class:`Evidence` at ``rate`` of pixel keypoints ``[T, 15, 2]`` at ``fps`` seen by ``camera``
    (resampled as :func:`anima.perceive.run.resample` does: a dropped joint stays dropped)."""
    from anima.perceive.run import resample

    kp, conf = resample(keypoints, fps, rate, confidence)
    return Evidence(camera.normalized(kp), conf, camera.R, camera.t)


def smooth_evidence(evidence: Evidence, sigma_s: float, rate: float) -> Evidence:
    """``evidence`` at ``rate`` low-passed in time like the estimate (:func:`anima.perceive.tracked.smooth`:
    a Gaussian of ``sigma_s`` seconds, the same look-ahead), confidence-weighted so that a dropped joint's
    (0, 0) never enters: keypoints ``G*(c x) / G*c``, confidences ``G*c`` (``sigma_s = 0``: unchanged)."""
    if sigma_s <= 0:
        return evidence
    from scipy.ndimage import gaussian_filter1d

    from anima.perceive.tracked import SMOOTHING_TRUNCATE

    def low_pass(a: np.ndarray) -> np.ndarray:
        return gaussian_filter1d(a, sigma_s * rate, axis=0, mode="nearest", truncate=SMOOTHING_TRUNCATE)

    weight = low_pass(evidence.confidence)
    observed = low_pass(evidence.observed * evidence.confidence[..., None]) / np.maximum(weight, 1e-12)[..., None]
    return Evidence(np.where(weight[..., None] > 0, observed, evidence.observed), weight, evidence.cam_rot,
                    evidence.cam_t)


def refine_sequence(unit: RefinementUnit, root_pos: np.ndarray, root_rot: np.ndarray, angles: np.ndarray,
                    evidence: Evidence, limits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(root positions ``[T, 3]``, angles ``[T, D]`` clipped to ``limits [D, 2]``) of the poses ``root_pos``,
    ``root_rot [T, 3, 3]``, ``angles`` refined frame by frame against ``evidence`` (module docstring)."""
    t = len(angles)
    with torch.no_grad():
        pos, refined = unit(*(torch.as_tensor(a, dtype=torch.float64) for a in (root_pos, root_rot, angles)),
                            torch.as_tensor(evidence.observed[:t]), torch.as_tensor(evidence.confidence[:t]),
                            torch.as_tensor(evidence.cam_rot), torch.as_tensor(evidence.cam_t))
    return pos.numpy(), np.clip(refined.numpy(), limits[:, 0], limits[:, 1])


STREAMING_FRAMES = 150


def streaming_fps(unit: RefinementUnit, root_pos: np.ndarray, root_rot: np.ndarray, angles: np.ndarray,
                  evidence: Evidence, limits: np.ndarray) -> float:
    """Frames per CPU second when each of the first :data:`STREAMING_FRAMES` frames is refined as it arrives
    (one :func:`refine_sequence` call per frame, one torch thread: the real-time rate on one core)."""
    import time

    n = min(STREAMING_FRAMES, len(angles))
    start = time.process_time()
    for i in range(n):
        frame = Evidence(evidence.observed[i : i + 1], evidence.confidence[i : i + 1], evidence.cam_rot,
                         evidence.cam_t)
        refine_sequence(unit, root_pos[i : i + 1], root_rot[i : i + 1], angles[i : i + 1], frame, limits)
    return n / (time.process_time() - start)


def unit_payload(unit: RefinementUnit) -> dict:
    """The architecture a checkpoint stores to rebuild ``unit`` (:func:`load_refiner`; the humanoid is always
    :data:`anima.perceive.ik.HUMANOID`, the tracker's)."""
    return {"hidden": unit.hidden, "iterations": unit.iterations}


def load_refiner(path: str | Path, iterations: int | None = None) -> RefinementUnit:
    """The refinement unit of a checkpoint (a run's ``checkpoint.pt`` or an exported file: its picked
    weights), with ``iterations`` replacing the trained number when given."""
    from anima.checkpoint import load_checkpoint
    from anima.errors import CheckpointError
    from anima.humanoid import load_preset
    from anima.perceive.ik import HUMANOID

    payload = load_checkpoint(path)
    if payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a refinement-unit checkpoint (format {payload.get('format')!r}, "
                              f"want {FORMAT!r})")
    arch = payload["arch"]
    unit = RefinementUnit(load_preset(HUMANOID), arch["hidden"], iterations or arch["iterations"])
    unit.load_state_dict(payload["best_state"])
    return unit.eval()
