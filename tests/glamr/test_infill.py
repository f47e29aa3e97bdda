"""Infillers: hand examples of the baselines, the sliding window, the CVAE's visible-only attention."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from anima.forecast.losses import gaussian_kl
from anima.glamr.infill import (
    ConvAE,
    ConvAEArch,
    InfillerArch,
    InfillerCVAE,
    WindowSpec,
    gaussian_kl_between,
    last_pose_infill,
    linear_infill,
    linear_window,
    random_window_mask,
    sliding_infill,
    time_encoding,
)


def test_linear_and_last_pose_hand_example():
    angles = np.array([[0.0, 10.0], [np.nan, np.nan], [np.nan, np.nan], [3.0, 4.0], [np.nan, np.nan]])
    vis = np.array([True, False, False, True, False])
    np.testing.assert_allclose(linear_infill(angles, vis), [[0, 10], [1, 8], [2, 6], [3, 4], [3, 4]])
    np.testing.assert_allclose(last_pose_infill(angles, vis), [[0, 10], [0, 10], [0, 10], [3, 4], [3, 4]])
    late = np.array([False, False, False, True, False])
    np.testing.assert_allclose(last_pose_infill(angles, late)[:3], [[3, 4]] * 3)  # before any: first visible
    with pytest.raises(ValueError, match="no visible"):
        linear_infill(angles, np.zeros(5, dtype=bool))


@pytest.mark.parametrize("t", [7, 50, 51, 95, 130])
def test_sliding_window_fills_every_hidden_frame_from_its_window(t):
    spec = WindowSpec()
    rng = np.random.default_rng(t)
    angles = rng.normal(size=(t, 3)).astype(np.float32)
    vis = rng.random(t) < 0.4
    calls = []

    def predict(win, known):  # answers "window start + frame index" so each fill reveals its window
        calls.append(known.copy())
        start = len(calls) - 1
        return np.full(win.shape, 1000.0 * start, dtype=np.float32) + np.arange(win.shape[1])[None, :, None]

    out = sliding_infill(angles, vis, spec, predict)
    np.testing.assert_array_equal(out[vis], angles[vis])
    assert np.isfinite(out).all()
    hidden = np.flatnonzero(~vis)
    frame_in_window = out[hidden, 0] % 1000  # filled values encode the frame's position inside its window
    assert (frame_in_window < spec.context + spec.infill).all()
    for k, known in enumerate(calls[1:], start=1):  # later windows see their context as known
        assert known[0, : spec.context].all(), k


def test_training_mask_keeps_context():
    spec = WindowSpec()
    mask = random_window_mask(np.random.default_rng(0), 64, spec, (10, 40))
    assert mask[:, : spec.context].all()
    hidden = (~mask[:, : spec.context + spec.infill]).sum(1)
    assert hidden.min() >= 1 and (~mask).sum(1).max() <= 40 + spec.lookahead


def test_cvae_ignores_values_on_hidden_frames():
    torch.manual_seed(0)
    net = InfillerCVAE(InfillerArch(pose_dim=5, d_model=16, heads=2, ff=32, nz=4)).eval()
    poses = torch.randn(2, 50, 5)
    visible = torch.ones(2, 50, dtype=torch.bool)
    visible[:, 15:35] = False
    changed = poses.clone()
    changed[:, 15:35] = 100.0 * torch.randn(2, 20, 5)
    a = net.sample(poses, visible, mean=True)
    b = net.sample(changed, visible, mean=True)
    torch.testing.assert_close(a, b)
    changed[:, 5] += 1.0  # a visible frame does matter
    assert not torch.allclose(net.sample(changed, visible, mean=True), a)
    recon, post, prior = net.train()(poses, visible, poses)
    assert recon.shape == poses.shape and post[0].shape == prior[0].shape == (2, 4)


def test_convae_shapes_and_mask_use():
    net = ConvAE(ConvAEArch(pose_dim=4, channels=8))
    x = torch.randn(3, 50, 4)
    vis = torch.ones(3, 50, dtype=torch.bool)
    vis[:, 20:30] = False
    y = net(x, vis)
    assert y.shape == x.shape
    x2 = x.clone()
    x2[:, 20:30] = 50.0
    torch.testing.assert_close(net(x2, vis), y)  # hidden values are zeroed before the network sees them


def test_time_encoding_depends_on_time_index_not_position():
    frames = torch.tensor([[0, 1, 2], [10, 11, 12]])
    enc = time_encoding(frames, 8)
    assert enc.shape == (2, 3, 8)
    torch.testing.assert_close(enc[0, 0], torch.tensor([0.0, 1.0] * 4))
    assert not torch.allclose(enc[0], enc[1])


def test_kl_between_gaussians():
    mu, logvar = torch.randn(3, 4), torch.randn(3, 4)
    torch.testing.assert_close(gaussian_kl_between(mu, logvar, torch.zeros(3, 4), torch.zeros(3, 4)),
                               gaussian_kl(mu, logvar))
    torch.testing.assert_close(gaussian_kl_between(mu, logvar, mu, logvar), torch.zeros(3))
    one = gaussian_kl_between(torch.tensor([[1.0]]), torch.zeros(1, 1), torch.zeros(1, 1), torch.zeros(1, 1))
    assert one.item() == pytest.approx(0.5)  # KL(N(1, 1) || N(0, 1)) = 1/2


def test_linear_window_matches_linear_infill_and_ignores_hidden_values():
    rng = np.random.default_rng(3)
    poses = rng.normal(size=(4, 50, 3)).astype(np.float32)
    vis = rng.random((4, 50)) < 0.3
    vis[3] = False  # no visible frame: zeros (the mean pose)
    out = linear_window(torch.from_numpy(poses), torch.from_numpy(vis)).numpy()
    for b in range(3):
        np.testing.assert_allclose(out[b], linear_infill(poses[b], vis[b]), atol=1e-5)
    np.testing.assert_array_equal(out[3], 0.0)
    poses[~vis] = 1e3
    np.testing.assert_allclose(linear_window(torch.from_numpy(poses), torch.from_numpy(vis)).numpy(), out, atol=1e-4)


def test_residual_cvae_with_a_zero_head_is_linear_interpolation():
    torch.manual_seed(0)
    net = InfillerCVAE(InfillerArch(pose_dim=5, d_model=16, heads=2, ff=32, nz=4, residual=True)).eval()
    torch.nn.init.zeros_(net.out[-1].weight)
    torch.nn.init.zeros_(net.out[-1].bias)
    poses = torch.randn(2, 50, 5)
    visible = torch.ones(2, 50, dtype=torch.bool)
    visible[:, 15:35] = False
    torch.testing.assert_close(net.sample(poses, visible, mean=True), linear_window(poses, visible))
