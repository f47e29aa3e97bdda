"""The kinematic policy as a motion generator: 1 s of motion in, the next 2 s out as a cmu08 qpos sequence.

Dual-policy control (thesis ch. 2) alternates forever: kappa proposes the next ``FUTURE`` frames from the
last ``PAST`` frames of the reference with a fresh ``z ~ N(0, I)``, the physics policy tracks them, and the
generated frames become the next segment's past. :func:`next_segment` is one kappa step;
:func:`kinematic_rollout` chains ``n`` of them without physics (the reference the tracker would follow).
"""

from __future__ import annotations

import numpy as np
import torch

from anima.synthesize.checkpoints import Predictor
from anima.synthesize.data import FPS, PAST
from anima.synthesize.features import features_to_qpos, qpos_features, twist_heading


def next_segment(predictor: Predictor, past_qpos: np.ndarray,
                 generator: torch.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One sampled segment after ``past_qpos [PAST + 1, 7 + D]`` (the extra first frame gives velocities).

    Returns:
        (features ``[FUTURE, V]``, qpos ``[FUTURE, 7 + D]`` continuing from ``past_qpos[-1]``).
    """
    features, qpos = next_segments(predictor, np.asarray(past_qpos)[None], [generator])
    return features[0], qpos[0]


def next_segments(predictor: Predictor, past_qpos: np.ndarray,
                  generators: list[torch.Generator | None]) -> tuple[np.ndarray, np.ndarray]:
    """:func:`next_segment` for ``B`` pasts ``[B, PAST + 1, 7 + D]`` in one network call; segment ``b``
    draws its latent from ``generators[b]``, so it does not depend on which others share the call.

    Returns:
        (features ``[B, FUTURE, V]``, qpos ``[B, FUTURE, 7 + D]``).
    """
    past_qpos = np.asarray(past_qpos, dtype=np.float64)
    if past_qpos.ndim != 3 or past_qpos.shape[1] != PAST + 1:
        raise ValueError(f"each past must hold {PAST + 1} frames ({PAST} plus one for velocities): past_qpos "
                         f"[B, {PAST + 1}, nq], got shape {past_qpos.shape}")
    if len(generators) != len(past_qpos):
        raise ValueError(f"{len(past_qpos)} pasts but {len(generators)} generators")
    past = np.stack([qpos_features(q, FPS) for q in past_qpos])
    nz = predictor.latent_size
    z = torch.stack([torch.randn(1, nz, generator=g) for g in generators])
    features = predictor.decode(past, z)[:, 0]
    qpos = np.stack([features_to_qpos(f, q[-1, :3], float(twist_heading(q[-1, 3:7])), FPS)
                     for f, q in zip(features, past_qpos, strict=True)])
    return features, qpos


def kinematic_rollout(predictor: Predictor, start_qpos: np.ndarray, segments: int, seed: int = 0) -> np.ndarray:
    """``segments`` chained kappa segments after ``start_qpos [PAST + 1, 7 + D]``: ``[segments * FUTURE, 7 + D]``.

    Each segment conditions on the last ``PAST + 1`` frames so far (generated ones after the first) and
    draws its own latent from a generator seeded with ``seed``.
    """
    generator = torch.Generator().manual_seed(seed)
    history = np.asarray(start_qpos, dtype=np.float64)
    out = []
    for _ in range(segments):
        _, qpos = next_segment(predictor, history[-(PAST + 1) :], generator)
        out.append(qpos)
        history = np.concatenate([history, qpos])
    return np.concatenate(out)
