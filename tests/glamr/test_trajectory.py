"""The trajectory predictor's starting point and its training windows."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from anima.glamr.train import PoseStats, WindowSampler
from anima.glamr.trajectory import TrajArch, TrajectoryCVAE, to_world


@pytest.mark.parametrize("output", ["ego", "global"])
def test_untrained_predictor_starts_near_standing_still(output):
    # a zero head must mean "no step, upright, no turn": (cos, sin) = (0, 0) would make atan2 turn noise into
    # random heading changes (about 140 deg per frame at init before the fix)
    torch.manual_seed(0)
    net = TrajectoryCVAE(TrajArch(20, output=output, hidden=32, nz=4))
    pred = net.sample(torch.randn(3, 40, 20), mean=True)
    pos, rot = to_world(pred, output)
    if output == "ego":
        assert torch.atan2(pred[..., 10], pred[..., 9]).abs().mean() < np.deg2rad(10.0)
    up = rot[..., 2, 2]  # the root's z axis stays near world up
    assert up.mean() > 0.9
    torch.nn.init.zeros_(net.out[-1].weight)
    torch.nn.init.zeros_(net.out[-1].bias)
    pos, rot = to_world(net.sample(torch.randn(1, 10, 20), mean=True), output)
    torch.testing.assert_close(pos, torch.zeros_like(pos))
    torch.testing.assert_close(rot, torch.eye(3).expand_as(rot))


class _Clip:
    def __init__(self, name: str, frames: int):
        self.name, self.num_frames = name, frames
        self.arrays = {"gt_angles": np.arange(frames, dtype=float)[:, None] * np.ones((1, 2))}

    def __getitem__(self, key):
        return self.arrays[key]


def test_window_sampler_draws_every_length_in_range_and_keeps_short_clips():
    clips = [_Clip("short", 35), _Clip("long", 200)]
    stats = PoseStats(np.zeros(2), np.ones(2))
    sampler = WindowSampler(clips, 30, stats, max_length=90)
    rng = np.random.default_rng(0)
    lengths, used_short = set(), False
    for _ in range(600):
        picks = sampler.draw(rng, 4)
        assert len({n for _, _, n in picks}) == 1  # one length per batch
        poses = sampler.poses(picks).numpy()
        for (i, start, n), window in zip(picks, poses, strict=True):
            assert start + n <= clips[i].num_frames
            np.testing.assert_array_equal(window[:, 0], np.arange(start, start + n))  # the clip's own frames
            used_short |= i == 0
        lengths.add(picks[0][2])
    assert min(lengths) == 30 and max(lengths) == 90 and used_short
    fixed = WindowSampler(clips, 50, stats)
    assert {n for _, _, n in fixed.draw(rng, 8)} == {50} and fixed.seqs == clips[1:]
