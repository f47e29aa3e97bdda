"""DPP loss, DLow energies and KL terms against small direct computations."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import torch

from anima.forecast.dsf import greedy_dpp_map
from anima.forecast.losses import (
    cvae_loss,
    diversity_energy,
    dlow_kl,
    dpp_diversity_loss,
    dpp_kernel,
    dpp_quality,
    expected_cardinality,
    gaussian_kl,
    pairwise_sq_dist,
    quality_radius,
    recon_energy,
)


def test_expected_cardinality_matches_eigenvalues_and_inverse():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(5, 5))
    kernel = a @ a.T
    lam = np.linalg.eigvalsh(kernel)
    direct = np.trace(np.eye(5) - np.linalg.inv(kernel + np.eye(5)))
    got = expected_cardinality(torch.tensor(kernel)[None]).item()
    assert got == pytest.approx(np.sum(lam / (lam + 1)), rel=1e-10)
    assert got == pytest.approx(direct, rel=1e-10)
    assert dpp_diversity_loss(torch.tensor(kernel)[None]).item() == pytest.approx(-direct, rel=1e-10)


def test_dpp_kernel_is_float64_and_built_from_similarity_and_quality():
    torch.manual_seed(0)
    x = torch.randn(1, 3, 2, 2)
    z = torch.randn(1, 3, 4) * 2
    scale, radius = 0.3, 2.0
    kernel = dpp_kernel(x, z, scale, radius)[0]
    assert kernel.dtype == torch.float64
    for i, j in itertools.product(range(3), range(3)):
        d2 = float(((x[0, i] - x[0, j]) ** 2).sum())
        ri = 1.0 if z[0, i].norm() <= radius else math.exp(-float(z[0, i] @ z[0, i]) + radius**2)
        rj = 1.0 if z[0, j].norm() <= radius else math.exp(-float(z[0, j] @ z[0, j]) + radius**2)
        assert kernel[i, j].item() == pytest.approx(ri * math.exp(-scale * d2) * rj, rel=1e-6)


def test_quality_radius_and_quality():
    from scipy.stats import chi2

    assert quality_radius(128, 0.9) ** 2 == pytest.approx(chi2.ppf(0.9, 128))
    z = torch.tensor([[[0.5, 0.0], [3.0, 0.0]]])
    q = dpp_quality(z, radius=1.0, omega=2.0)[0]
    assert q[0].item() == pytest.approx(2.0)
    assert q[1].item() == pytest.approx(2.0 * math.exp(-9.0 + 1.0))


def test_greedy_dpp_map_matches_brute_force_greedy():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(6, 2))
    s = np.exp(-0.5 * ((pts[:, None] - pts[None]) ** 2).sum(-1))
    kernel = 4.0 * s  # omega = 2
    picked = greedy_dpp_map(kernel)
    chosen, cur = [], 0.0
    while True:
        gains = {
            i: np.log(np.linalg.det(kernel[np.ix_([*chosen, i], [*chosen, i])])) for i in range(6) if i not in chosen
        }
        if not gains:
            break
        best = max(gains, key=gains.get)
        if gains[best] - cur < 0:
            break
        chosen.append(best)
        cur = gains[best]
    assert picked == chosen
    assert len(picked) >= 2


def test_greedy_dpp_map_with_unit_quality_returns_one_item():
    # digest 8.7: with omega = 1 and S_ii = 1 every second item has a negative log det gain
    pts = np.arange(4.0)[:, None]
    s = np.exp(-((pts - pts.T) ** 2))
    assert len(greedy_dpp_map(s)) == 1


def test_dlow_energies_against_loops():
    torch.manual_seed(0)
    x = torch.randn(2, 4, 3, 5)
    gt = torch.randn(2, 3, 5)
    sigma = 7.0
    e_d, e_r = 0.0, 0.0
    for b in range(2):
        acc = 0.0
        for i in range(4):
            for j in range(4):
                if i != j:
                    acc += math.exp(-float(((x[b, i] - x[b, j]) ** 2).sum()) / sigma)
        e_d += acc / (4 * 3) / 2
        e_r += min(float(((x[b, k] - gt[b]) ** 2).sum()) for k in range(4)) / 2
    assert diversity_energy(x, sigma).item() == pytest.approx(e_d, rel=1e-5)
    assert recon_energy(x, gt).item() == pytest.approx(e_r, rel=1e-5)
    d2 = pairwise_sq_dist(x)
    assert torch.all(d2.diagonal(dim1=1, dim2=2) == 0)


def test_dlow_kl_matches_closed_form_and_torch():
    torch.manual_seed(0)
    a = torch.randn(2, 3, 4)
    b = torch.randn(2, 3, 4)
    ref = (
        torch.distributions.kl_divergence(torch.distributions.Normal(b, a.abs()), torch.distributions.Normal(0.0, 1.0))
        .sum(-1)
        .mean()
    )
    assert dlow_kl(a, b, eps=0.0).item() == pytest.approx(ref.item(), rel=1e-5)
    assert dlow_kl(torch.ones(1, 2, 3), torch.zeros(1, 2, 3)).item() == pytest.approx(0.0, abs=1e-6)


def test_cvae_loss_terms():
    recon = torch.zeros(2, 3, 2)
    future = torch.ones(2, 3, 2)
    last = torch.full((2, 2), 2.0)
    mu, logvar = torch.zeros(2, 4), torch.zeros(2, 4)
    loss, terms = cvae_loss(recon, future, last, mu, logvar, beta=0.5, lambda_v=10.0)
    assert terms["recon"] == pytest.approx(6.0)  # 6 squared errors of 1 per sample
    assert terms["cont"] == pytest.approx(8.0)  # ||0 - (2, 2)||^2
    assert terms["kl"] == pytest.approx(0.0)
    assert loss.item() == pytest.approx(6.0 + 80.0)
    mu2 = torch.ones(1, 3)
    assert gaussian_kl(mu2, torch.zeros(1, 3)).item() == pytest.approx(1.5)
