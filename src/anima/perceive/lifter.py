"""KinPose, the kinematic baseline: a causal temporal 2D -> 3D lifter, and the root placed by camera geometry.

**Input features** (:func:`input_features`, per frame, 47 values): the keypoints in undistorted normalized
camera coordinates ``(a, b) = (x_c / z_c, y_c / z_c)`` (:meth:`Camera.normalized`, so any intrinsics work),
moved to their confidence-weighted centroid ``c`` and divided by their confidence-weighted RMS radius (30
values, 0 for a joint of confidence 0), the 15 confidences, and ``c`` itself (2 values: where the person is
in the view, which sets the perspective).

**Network** (:class:`CausalLifter`, VideoPose3D's temporal convolutions made causal): a convolution of
width ``w_0`` over the 47 features, then one residual block per later width ``w_i`` (a convolution of
width ``w_i`` with dilation ``w_0 ... w_{i-1}``, then a 1 x 1 convolution; batch norm, ReLU and dropout after
each; the skip connection takes the block's last frames), then a 1 x 1 convolution to 42 values. Every
convolution is unpadded, so the output at frame ``t`` sees exactly frames ``t - RF + 1 .. t`` (``RF`` =
the product of the widths, 27 frames = 0.45 s at 60 Hz by default); the first frame is repeated ``RF - 1``
times before the sequence, so frame 0 has an output and nothing from the future is ever used.

**Output**: the 14 non-pelvis joints relative to the pelvis, in the camera frame, meters.

**Root placement** (:func:`place_root`): per frame, the camera-frame pelvis position ``T`` that best
reprojects the lifted skeleton ``P_j + T`` onto the keypoints: for each joint, ``a_j = (X_j + T_x) / (Z_j + T_z)``
is linear in ``T``: ``T_x - a_j T_z = a_j Z_j - X_j`` (and the same for ``b``); the confidence-weighted
least-squares solution of these ``2 J`` equations (exact for a perfect lift and keypoints; it minimizes an
algebraic, depth-weighted error rather than the pixel error, the usual closed form). A frame with fewer
than 2 confident joints keeps the previous frame's ``T``. Then ``X_world = R^T (P + T - t)``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import nn

from anima.perceive.cameras import Camera

NUM_JOINTS = 15
FEATURES = 3 * NUM_JOINTS + 2
OUTPUTS = 3 * (NUM_JOINTS - 1)
MIN_ROOT_JOINTS = 2


def input_features(keypoints: np.ndarray, confidence: np.ndarray, camera: Camera) -> np.ndarray:
    """``[T, 47]`` float32 features (module docstring) of pixel keypoints ``[T, 15, 2]`` with ``confidence [T, 15]``."""
    ab = camera.normalized(keypoints)
    w = confidence[..., None]
    total = np.maximum(w.sum(1, keepdims=True), 1e-6)
    center = (w * ab).sum(1, keepdims=True) / total
    radius = np.sqrt((w * (ab - center) ** 2).sum((1, 2), keepdims=True) / total)
    shape = np.where(w > 0, (ab - center) / np.maximum(radius, 1e-6), 0.0)
    return np.concatenate([shape.reshape(len(ab), -1), confidence, center[:, 0]], axis=1).astype(np.float32)


@dataclasses.dataclass(frozen=True)
class LifterArch:
    """The architecture of :class:`CausalLifter` (saved with every checkpoint)."""

    widths: tuple[int, ...] = (3, 3, 3)
    channels: int = 128
    dropout: float = 0.25

    @property
    def receptive_field(self) -> int:
        return int(np.prod(self.widths))


class CausalLifter(nn.Module):
    """Features ``[B, T + RF - 1, 47]`` -> root-relative camera-frame joints ``[B, T, 15, 3]`` (module docstring)."""

    def __init__(self, arch: LifterArch):
        super().__init__()
        self.arch = arch
        c = arch.channels
        self.expand = nn.Sequential(nn.Conv1d(FEATURES, c, arch.widths[0], bias=False), nn.BatchNorm1d(c),
                                    nn.ReLU(), nn.Dropout(arch.dropout))
        self.blocks = nn.ModuleList()
        self.shrink_by = []
        dilation = arch.widths[0]
        for width in arch.widths[1:]:
            self.blocks.append(nn.Sequential(
                nn.Conv1d(c, c, width, dilation=dilation, bias=False), nn.BatchNorm1d(c), nn.ReLU(),
                nn.Dropout(arch.dropout), nn.Conv1d(c, c, 1, bias=False), nn.BatchNorm1d(c), nn.ReLU(),
                nn.Dropout(arch.dropout)))
            self.shrink_by.append((width - 1) * dilation)
            dilation *= width
        self.head = nn.Conv1d(c, OUTPUTS, 1)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        x = self.expand(features.transpose(1, 2))
        for block, shrink in zip(self.blocks, self.shrink_by, strict=True):
            x = x[..., shrink:] + block(x)  # the skip keeps the last frames: causal alignment
        rel = self.head(x).transpose(1, 2).reshape(features.shape[0], -1, NUM_JOINTS - 1, 3)
        return torch.cat([torch.zeros_like(rel[:, :, :1]), rel], dim=2)


def pad_causal(features: np.ndarray, receptive_field: int) -> np.ndarray:
    """``[T, F]`` -> ``[T + RF - 1, F]``: the first frame repeated in front."""
    return np.concatenate([np.repeat(features[:1], receptive_field - 1, axis=0), features], axis=0)


def lift(model: CausalLifter, features: np.ndarray) -> np.ndarray:
    """Root-relative camera-frame joints ``[T, 15, 3]`` of one sequence's features ``[T, 47]`` (eval mode)."""
    model.eval()
    with torch.no_grad():
        x = torch.from_numpy(pad_causal(features, model.arch.receptive_field))[None]
        return model(x)[0].double().numpy()


def place_root(relative: np.ndarray, ab: np.ndarray, confidence: np.ndarray) -> np.ndarray:
    """Camera-frame pelvis positions ``[T, 3]`` (module docstring) for root-relative camera-frame joints
    ``relative [T, J, 3]`` and their observed normalized coordinates ``ab [T, J, 2]`` with ``confidence [T, J]``."""
    t, j, _ = relative.shape
    rows = np.zeros((t, 2 * j, 3))
    rows[:, 0::2, 0] = 1.0
    rows[:, 1::2, 1] = 1.0
    rows[:, 0::2, 2] = -ab[..., 0]
    rows[:, 1::2, 2] = -ab[..., 1]
    rhs = np.empty((t, 2 * j))
    rhs[:, 0::2] = ab[..., 0] * relative[..., 2] - relative[..., 0]
    rhs[:, 1::2] = ab[..., 1] * relative[..., 2] - relative[..., 1]
    w = np.repeat(confidence, 2, axis=1)
    normal = np.einsum("tki,tk,tkj->tij", rows, w, rows)
    target = np.einsum("tki,tk,tk->ti", rows, w, rhs)
    out = np.zeros((t, 3))
    enough = (confidence > 0).sum(1) >= MIN_ROOT_JOINTS
    out[enough] = np.linalg.solve(normal[enough], target[enough][..., None])[..., 0]
    for i in np.flatnonzero(~enough):  # no evidence: hold the last placement (or 3 m ahead at the start)
        out[i] = out[i - 1] if i > 0 else np.array([0.0, 0.0, 3.0])
    return out


def estimate_world(model: CausalLifter, keypoints: np.ndarray, confidence: np.ndarray, camera: Camera
                   ) -> np.ndarray:
    """KinPose end to end: world joints ``[T, 15, 3]`` (m) from pixel keypoints ``[T, 15, 2]`` and confidences."""
    relative = lift(model, input_features(keypoints, confidence, camera))
    root = place_root(relative, camera.normalized(keypoints), confidence)
    return camera.to_world(relative + root[:, None])


def load_lifter(payload: dict) -> CausalLifter:
    """The model of a checkpoint payload (its ``best_state``: the weights picked on validation)."""
    arch = payload["arch"]
    model = CausalLifter(LifterArch(tuple(arch["widths"]), arch["channels"], arch["dropout"]))
    model.load_state_dict(payload["best_state"])
    return model.eval()
