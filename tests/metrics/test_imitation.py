"""Imitation metrics on hand examples."""

import numpy as np
import pytest

from anima.metrics.imitation import acceleration_error_mm, imitation_success, mpjpe_global_mm, mpjpe_mm


def _ref(t=5):
    pos = np.zeros((t, 3, 3))
    pos[:, 1, 0] = 1.0
    pos[:, 2, 2] = 1.0
    pos[:, :, 0] += np.arange(t)[:, None] * 0.1  # walking along x
    return pos


def test_global_and_root_relative_mpjpe():
    ref = _ref()
    shifted = ref + np.array([0.0, 0.03, 0.04])  # whole body 5 cm off
    assert mpjpe_global_mm(shifted, ref) == pytest.approx(50.0)
    assert mpjpe_mm(shifted, ref) == pytest.approx(0.0, abs=1e-9)  # root-relative ignores the offset
    bent = ref.copy()
    bent[:, 2, 2] += 0.02  # one of the two non-root joints 2 cm off
    assert mpjpe_mm(bent, ref) == pytest.approx(10.0)


def test_acceleration_error():
    ref = _ref()
    assert acceleration_error_mm(ref, ref) == 0.0
    jitter = ref.copy()
    jitter[2, 0, 0] += 0.001  # one joint 1 mm off in the middle frame: a = (1, -2, 1) mm at frames 1..3
    # errors at the three interior frames for that joint: 1, 2, 1 mm; mean over 3 frames x 3 joints
    assert acceleration_error_mm(jitter, ref) == pytest.approx(4.0 / 9.0)
    assert acceleration_error_mm(ref[:2], ref[:2]) == 0.0


def test_success_needs_the_whole_clip_and_small_errors():
    ref = _ref()
    assert imitation_success(ref, ref, fell=False, expected_frames=5)
    assert not imitation_success(ref[:3], ref[:3], fell=False, expected_frames=5)
    assert not imitation_success(ref, ref, fell=True, expected_frames=5)
    drift = ref.copy()
    drift[4] += 0.6
    assert not imitation_success(drift, ref, fell=False, expected_frames=5)
