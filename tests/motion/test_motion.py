import numpy as np
import pytest

from anima.motion.rotations import quat_angle, quat_conj, quat_mul


def test_resample_frame_count_and_duration(walk):
    m30 = walk.resample(30)
    assert m30.fps == 30
    assert m30.num_frames == int(np.floor(walk.duration * 30)) + 1 == 86


def test_resample_hits_original_frames(walk):
    m30 = walk.resample(30)  # every 4th source frame coincides
    src = walk.global_positions()[::4][: m30.num_frames]
    assert np.abs(m30.global_positions() - src).max() < 1e-9


def test_resample_midframes_are_slerped(walk):
    m240 = walk.resample(240)
    mid = m240.global_positions()[1::2][:100]
    a, b = walk.global_positions()[:100], walk.global_positions()[1:101]
    # halfway poses lie between their neighbours (within the small-angle chord error)
    assert np.abs(mid - 0.5 * (a + b)).max() < 2e-3
    qa, qm = walk.root_quat[:100], m240.root_quat[1::2][:100]
    half = quat_angle(quat_mul(quat_conj(qa), qm))
    full = quat_angle(quat_mul(quat_conj(qa), walk.root_quat[1:101]))
    assert np.allclose(half, 0.5 * full, atol=1e-6)


def test_resample_rejects_bad_rate(walk):
    with pytest.raises(ValueError):
        walk.resample(0)


def _angles_by_name(motion, skeleton):
    """The clip's hinge angles on ``skeleton`` by DoF name, zero where the clip has none."""
    from dataclasses import replace

    src = {n: i for i, n in enumerate(motion.skeleton.dof_names)}
    angles = np.zeros((motion.num_frames, skeleton.num_dofs))
    for k, name in enumerate(skeleton.dof_names):
        if name in src:
            angles[:, k] = motion.angles[:, src[name]]
    return replace(motion, skeleton=skeleton, angles=angles)


def test_subset_keeps_positions_of_kept_joints_when_dropped_dofs_are_zero(walk):
    from anima.humanoid.presets import CMU08_BODIES, CMU08_LOCKED

    small = walk.skeleton.subset(CMU08_BODIES, locked=CMU08_LOCKED)
    assert small.num_joints == 20 and small.num_dofs == 32
    on_small = _angles_by_name(walk, small)
    back = _angles_by_name(on_small, walk.skeleton)  # dropped DoFs now zero
    kept = [walk.skeleton.index(n) for n in small.names]
    assert np.abs(back.global_positions()[:, kept] - on_small.global_positions()).max() < 1e-9
