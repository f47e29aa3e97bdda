"""The shipped KinPose: small, loadable, and it lifts a motion it never saw (no dataset needed)."""

from __future__ import annotations

import numpy as np

from anima.metrics.pose import mpjpe_mm
from anima.perceive.lifter import estimate_world
from anima.perceive.models import SHIPPED_KINPOSE, kinpose
from anima.perceive.virtual import CameraPrior, cmu_to_humaneva, virtual_view

from .conftest import synthetic_cameras

UNTRAINED_MPJPE_MM = 200.0  # a lifter with random weights is off by more than this


def test_shipped_model_is_small_and_lifts_the_shipped_cmu_walk(walk):
    assert SHIPPED_KINPOSE.stat().st_size < 2_000_000
    model = kinpose()
    assert 0.03 < model.sole_offset_m < 0.12
    joints = cmu_to_humaneva(walk.resample(60.0))[:240]
    prior = CameraPrior.from_cameras(synthetic_cameras(), np.array([0.3, 0.0, 0.9]), margin=0.0)
    camera, keypoints = virtual_view(joints, prior, np.random.default_rng(0))
    pred = estimate_world(model.model, keypoints, np.ones(keypoints.shape[:2]), camera)
    error = mpjpe_mm(pred, joints)
    assert error < 0.6 * UNTRAINED_MPJPE_MM, error
    assert np.abs(pred[:, 0] - joints[:, 0]).mean() < 0.5  # the root placed near the true pelvis (m)
