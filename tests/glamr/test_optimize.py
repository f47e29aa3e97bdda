"""Global optimization: camera initialization, the energy at the truth, batching, fitting the 2D evidence."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from anima.glamr.config import OptimConfig
from anima.glamr.geometry import global_to_ego
from anima.glamr.optimize import _ego_angle_form as angle_form
from anima.glamr.optimize import energy, initial_cameras, optimize, stack_problems
from anima.glamr.pipeline import _problem, root_frame_joints
from anima.motion.rotations import quat_to_matrix, rotvec_to_quat


def _truth(seq):
    pos, quat = seq["gt_root_pos"].astype(np.float64), seq["gt_root_quat"].astype(np.float64)
    ego = torch.tensor(global_to_ego(pos, quat), dtype=torch.float32)[None]
    local = root_frame_joints(seq, seq["gt_angles"].astype(np.float64)[None])
    return pos, quat, ego, local


def _true_rot6(seq) -> torch.Tensor:
    """The true cameras' rotations in the optimizer's 6D form (first two columns), batch of one."""
    return torch.tensor(np.concatenate([seq["cam_rot"][..., 0], seq["cam_rot"][..., 1]], -1))[None]


def _energy_at_truth_setup(seq):
    """(problem, default config, true trajectory, true camera rotations and translations) of a sequence."""
    _, _, ego, local = _truth(seq)
    return (_problem(seq, local, ego), OptimConfig(), angle_form(ego), _true_rot6(seq),
            torch.tensor(seq["cam_trans"])[None])


def test_initial_cameras_recover_true_cameras(clean_sequence):
    s = clean_sequence
    pos, quat, _, _ = _truth(s)
    rot, trans = initial_cameras(pos, quat_to_matrix(quat), s["est_root_pos"], s["est_root_quat"], s["visible"])
    vis = s["visible"]
    np.testing.assert_allclose(rot[vis], s["cam_rot"][vis], atol=1e-4)
    np.testing.assert_allclose(trans[vis], s["cam_trans"][vis], atol=1e-3)
    assert np.isfinite(rot).all() and np.isfinite(trans).all()  # hidden frames interpolated


def test_energy_is_near_zero_at_the_truth_and_grows_off_it(clean_sequence):
    s = clean_sequence
    prob, cfg, traj, rot6, trans = _energy_at_truth_setup(s)
    _, terms = energy(cfg, prob, traj, rot6, trans)
    assert terms["2d"] < 1e-3 and terms["rot"] < 1e-3 and terms["trans"] < 1e-3 and terms["reg"] == 0.0
    shifted = dict(traj, dxy=traj["dxy"] + 0.01)
    _, moved = energy(cfg, prob, shifted, rot6, trans)
    assert moved["2d"] > 10 * terms["2d"] + 1e-2 and moved["reg"] > 0.1


def test_optimization_fits_keypoints_from_perturbed_cameras(clean_sequence):
    s = clean_sequence
    _, _, ego, local = _truth(s)
    prob = _problem(s, local, ego)
    trans0 = s["cam_trans"][None] + np.array([0.3, -0.2, 0.5], dtype=np.float32)  # a wrong camera position
    cfg = OptimConfig(iters_cam=300, iters_all=0)  # stage 1 alone: cameras only
    traj = angle_form(ego)
    rot6 = _true_rot6(s)
    _, before = energy(cfg, prob, traj, rot6, torch.tensor(trans0))
    _, after = optimize(cfg, prob, s["cam_rot"][None], trans0)
    assert after["2d"] < 0.2 * before["2d"]


def test_batched_rows_are_independent(clean_sequence, sequence):
    a, b = clean_sequence, sequence
    probs, cams = [], []
    n = a.num_frames
    for s, frames in ((a, n), (b, 70)):
        sl = slice(0, frames)
        _, _, ego, local = _truth(s)
        p = _problem(s, local, ego)
        for f in ("local_joints", "ego", "kp2d", "kp_weight", "est_rot", "est_pos", "visible", "valid"):
            setattr(p, f, getattr(p, f)[:, sl])
        probs.append(p)
        cams.append((s["cam_rot"][sl] * 1.0, s["cam_trans"][sl] + 0.2))
    cfg = OptimConfig(iters_cam=5, iters_all=5)
    alone, _ = optimize(cfg, probs[1], cams[1][0][None], cams[1][1][None])
    pad = lambda x, n: np.concatenate([x, np.repeat(x[-1:], n - len(x), 0)])  # noqa: E731
    both, _ = optimize(cfg, stack_problems(probs), np.stack([cams[0][0], pad(cams[1][0], n)]),
                       np.stack([cams[0][1], pad(cams[1][1], n)]))
    # xy steps and height have strong gradients; near-zero-gradient components (the tilt at the truth) move by
    # Adam's sign-like steps on float round-off, which differs between batch shapes
    torch.testing.assert_close(both[1, :70, :3], alone[0, :, :3], atol=2e-3, rtol=0.0)
    assert both.shape == (2, n, 11)


def test_bad_method_name(sequence):
    from anima.glamr.pipeline import run_method

    with pytest.raises(ValueError, match="unknown method"):
        run_method(sequence, "nope", None)


def test_second_difference_camera_prior_leaves_steady_motion_free(clean_sequence):
    # cameras sliding at a constant 1.5 m/s: the first-difference prior (still cameras) charges every frame,
    # the second-difference prior nothing but the one frame where a camera stops
    s = clean_sequence
    _, _, ego, local = _truth(s)
    prob = _problem(s, local, ego)
    t = s.num_frames
    rot = np.repeat(s["cam_rot"][:1], t, 0)
    centers = np.zeros((t, 3))
    centers[:, 0] = 1.5 / 30.0 * np.arange(t)
    stopping = centers.copy()
    stopping[t // 2 :, 0] = stopping[t // 2, 0]
    rot6 = torch.tensor(np.concatenate([rot[..., 0], rot[..., 1]], -1))[None]

    def smooth(order: int, c: np.ndarray) -> float:
        trans = torch.tensor(-np.einsum("tij,tj->ti", rot, c), dtype=torch.float32)[None]
        return energy(OptimConfig(cam_smooth_order=order), prob, angle_form(ego), rot6, trans)[1]["smooth"]

    assert smooth(1, centers) == pytest.approx((1.5 / 30.0 / 0.02) ** 2, rel=1e-3)
    assert smooth(2, centers) < 1e-3
    assert smooth(2, stopping) == pytest.approx((1.5 / 30.0 / 0.02) ** 2 / (t - 2), rel=1e-3)  # one kink
    with pytest.raises(Exception, match="cam_smooth_order"):
        OptimConfig(cam_smooth_order=3)


def test_regularizer_frees_only_the_world_gauge_at_frame_zero(clean_sequence):
    # moving the start (xy, heading) is a change of world frame and must cost nothing; the first frame's tilt and
    # height are real errors (a free first tilt turned the heading that G-MPJPE aligns on)
    s = clean_sequence
    prob, cfg, traj, rot6, trans = _energy_at_truth_setup(s)

    def reg_with(key: str, delta: float) -> float:
        moved = traj[key].clone()
        moved[:, 0] += delta
        return energy(cfg, prob, dict(traj, **{key: moved}), rot6, trans)[1]["reg"]

    assert reg_with("dxy", 1.0) == 0.0 and reg_with("dphi", 0.5) == 0.0
    assert reg_with("tilt", 0.1) > 0.0 and reg_with("z", 0.1) > 0.0


def test_optimization_does_not_depend_on_where_the_world_origin_is(sequence):
    # the same problem with the world shifted 30 m (the trajectory's first xy and the cameras with it) must give
    # the same trajectory: with world extrinsics as variables a camera rotation swung the camera about the
    # far-away origin, so the far problem converged differently (and slower) than the near one
    s = sequence
    _, _, ego, local = _truth(s)
    rot = np.asarray(quat_to_matrix(rotvec_to_quat(np.array([0.0, 0.05, 0.0]))) @ s["cam_rot"], dtype=np.float32)
    trans = s["cam_trans"] + np.array([0.2, -0.1, 0.3], dtype=np.float32)  # start from wrong cameras
    shift = np.array([30.0, 0.0, 0.0], dtype=np.float32)
    far = ego.clone()
    far[:, 0, :2] += torch.tensor(shift[:2])
    far_trans = trans - np.einsum("tij,j->ti", rot, shift)
    cfg = OptimConfig(iters_cam=40, iters_all=40, w_reg=1.0)
    near_out, _ = optimize(cfg, _problem(s, local, ego), rot[None], trans[None])
    far_out, _ = optimize(cfg, _problem(s, local, far), rot[None], far_trans[None])
    steps = [0, 1, 2, 9, 10]  # xy steps, height, heading change (the tilt has ~zero gradient: round-off moves it)
    # frames 1..: the old parameterization differed by 0.020 here, this one by 0.0045 (float32 round-off that
    # Adam's normalized steps amplify)
    torch.testing.assert_close(far_out[:, 1:, steps], near_out[:, 1:, steps], atol=1e-2, rtol=0.0)
    gauge = [0, 1, 9, 10]  # the first frame's xy and heading stay where they were
    torch.testing.assert_close(far_out[:, 0, gauge], far[:, 0, gauge], atol=1e-6, rtol=0.0)
