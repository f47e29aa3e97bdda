"""Stage III, the global trajectory predictor: body motion -> root trajectory (thesis ch. 6, digest §6.1).

A CVAE over LSTMs. Input: hinge angles ``[B, T, D]`` (normalized) of the infilled body motion. Output, per
frame, either
- ``ego`` (GLAMR): the 11-D egocentric trajectory of :mod:`anima.glamr.geometry`, turned into a world path by
  ``ego_to_global`` (the initial xy and heading are 0: the path starts at the origin facing +X), or
- ``global`` (the ablation "w/o egocentric trajectory", direct 6-DoF): root position (3) and 6D rotation (6)
  in the frame of the first frame.

Networks (digest [code] sizes in brackets): per-frame input MLP [512, 256] -> 128, a 2-layer bidirectional
context LSTM (128) [2-layer LSTM 256]; posterior: an LSTM over (context, target) mean-pooled -> ``(mu,
logvar)``; learned prior: an MLP on the mean-pooled context; decoder: a 2-layer LSTM over (context, ``z``) and
an output MLP. ``z`` is one vector per sequence.

The loss is computed after EgoToGlobal against the ground-truth world path: ``||tau - tau'||^2`` plus the
chordal rotation distance ``||R - R'||_F^2`` plus ``w_dphi * ||(cos, sin) dphi - (cos, sin) dphi'||^2`` (ego
only) plus ``w_kl * KL(q || p)``.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import nn

from anima.forecast.cvae import mlp
from anima.glamr.geometry import EGO_DIM, ego_to_global, rot6d_to_matrix
from anima.glamr.infill import gaussian_kl_between

OUTPUTS = {"ego": EGO_DIM, "global": 9}
IDENTITY_6D = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
STILL = {"ego": (0.0, 0.0, 0.0, *IDENTITY_6D, 1.0, 0.0), "global": (0.0, 0.0, 0.0, *IDENTITY_6D)}
"""The output a zero network gives: no step, upright, no turn. Without it an untrained network's (cos, sin)
heading change and 6D rotation are near zero, so ``atan2`` and Gram-Schmidt turn noise into random turns."""


@dataclasses.dataclass(frozen=True)
class TrajArch:
    pose_dim: int
    output: str = "ego"
    hidden: int = 128
    nz: int = 32
    in_mlp: tuple[int, ...] = (256,)


class TrajectoryCVAE(nn.Module):
    """``(poses [B, T, D], target [B, T, out]) -> prediction [B, T, out]``; see the module docstring."""

    def __init__(self, arch: TrajArch):
        super().__init__()
        if arch.output not in OUTPUTS:
            raise ValueError(f"unknown trajectory output {arch.output!r}; valid: {sorted(OUTPUTS)}")
        self.arch = arch
        h, nz, out = arch.hidden, arch.nz, OUTPUTS[arch.output]
        self.pose_in = mlp((arch.pose_dim, *arch.in_mlp, h), act=nn.ReLU)
        self.context = nn.LSTM(h, h, num_layers=2, batch_first=True, bidirectional=True)
        self.target_in = nn.Linear(out, h)
        self.post_rnn = nn.LSTM(3 * h, h, batch_first=True)
        self.post_out = nn.Linear(h, 2 * nz)
        self.prior_net = nn.Sequential(mlp((2 * h, h), act=nn.ReLU), nn.Linear(h, 2 * nz))
        self.decoder = nn.LSTM(2 * h + nz, h, num_layers=2, batch_first=True)
        self.out = nn.Sequential(mlp((h, h), act=nn.ReLU), nn.Linear(h, out))
        self.register_buffer("still", torch.tensor(STILL[arch.output]), persistent=False)

    def encode(self, poses: torch.Tensor) -> torch.Tensor:
        ctx, _ = self.context(self.pose_in(poses))
        return ctx

    def prior(self, ctx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mu, logvar = self.prior_net(ctx.mean(1)).chunk(2, dim=-1)
        return mu, logvar

    def posterior(self, ctx: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        feat, _ = self.post_rnn(torch.cat([ctx, self.target_in(target)], dim=-1))
        mu, logvar = self.post_out(feat.mean(1)).chunk(2, dim=-1)
        return mu, logvar

    def decode(self, ctx: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        feat, _ = self.decoder(torch.cat([ctx, z[:, None].expand(-1, ctx.shape[1], -1)], dim=-1))
        return self.out(feat) + self.still

    def forward(self, poses: torch.Tensor, target: torch.Tensor):
        """(prediction through the posterior, posterior (mu, logvar), prior (mu, logvar))."""
        ctx = self.encode(poses)
        post, prior = self.posterior(ctx, target), self.prior(ctx)
        z = post[0] + torch.randn_like(post[0]) * torch.exp(0.5 * post[1])
        return self.decode(ctx, z), post, prior

    @torch.no_grad()
    def sample(self, poses: torch.Tensor, generator: torch.Generator | None = None, mean: bool = False
               ) -> torch.Tensor:
        """Trajectories ``[B, T, out]`` with ``z`` from the learned prior (its mean when ``mean``)."""
        ctx = self.encode(poses)
        mu, logvar = self.prior(ctx)
        noise = torch.zeros_like(mu) if mean else torch.randn(mu.shape, generator=generator)
        return self.decode(ctx, mu + noise * torch.exp(0.5 * logvar))


def to_world(pred: torch.Tensor, output: str) -> tuple[torch.Tensor, torch.Tensor]:
    """Root positions ``[..., T, 3]`` and rotation matrices ``[..., T, 3, 3]`` of a predicted trajectory."""
    if output == "ego":
        return ego_to_global(pred)
    return pred[..., :3], rot6d_to_matrix(pred[..., 3:9])


def trajectory_loss(pred: torch.Tensor, target: torch.Tensor, output: str, gt_pos: torch.Tensor,
                    gt_rot: torch.Tensor, post, prior, w_kl: float, w_dphi: float
                    ) -> tuple[torch.Tensor, dict[str, float]]:
    """The loss of the module docstring, each term a mean per sequence. Shapes: pred/target ``[B, T, out]``,
    gt_pos ``[B, T, 3]`` (m), gt_rot ``[B, T, 3, 3]``."""
    pos, rot = to_world(pred, output)
    trans = (pos - gt_pos).pow(2).sum(-1).mean()
    orient = (rot - gt_rot).pow(2).sum((-1, -2)).mean()
    kl = gaussian_kl_between(*post, *prior).mean() / pred.shape[1]
    dphi = (pred[..., 9:11] - target[..., 9:11]).pow(2).sum(-1).mean() if output == "ego" else pos.new_zeros(())
    loss = trans + orient + w_dphi * dphi + w_kl * kl
    return loss, {"trans": trans.item(), "orient": orient.item(), "dphi": dphi.item(), "kl": kl.item()}
