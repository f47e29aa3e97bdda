"""Loss functions of the CVAE, DSF and DLow (pure functions of tensors; thesis ch. 8-9).

Shapes: ``B`` contexts, ``K`` (or ``N``) samples per context, ``T`` future frames, ``V`` pose dims, ``n_z``
latent dims. Distances between trajectories use the whole flattened ``T * V`` vector.
"""

from __future__ import annotations

import math

import torch


def gaussian_kl(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """``KL(N(mu, diag(exp(logvar))) || N(0, I))`` per row: ``[B, n_z]`` -> ``[B]``.

    ``KL = -0.5 * sum_d (1 + logvar_d - mu_d^2 - exp(logvar_d))``.
    """
    return -0.5 * torch.sum(1 + logvar - mu.pow(2) - logvar.exp(), dim=-1)


def cvae_loss(
    recon: torch.Tensor,
    future: torch.Tensor,
    last_pose: torch.Tensor,
    mu: torch.Tensor,
    logvar: torch.Tensor,
    beta: float,
    lambda_v: float,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Negative ELBO of the CVAE with the continuity term (digest 9.1 item 2, [C] form).

    ``loss = sum_{t,v} (y - ytilde)^2 / B + lambda_v * || c_H - ytilde_1 ||^2 / B + beta * sum KL / B``

    Args:
        recon, future: ``[B, T, V]`` reconstruction and ground truth, meters.
        last_pose: ``[B, V]`` last observed pose ``c_H``.
        mu, logvar: ``[B, n_z]`` posterior parameters.
        beta: KL weight (0.01 for HumanEva-I); lambda_v: continuity weight (1000).
    Returns:
        (scalar loss, dict of the float terms ``recon``, ``cont``, ``kl`` each per sample).
    """
    b = future.shape[0]
    rec = (recon - future).pow(2).sum() / b
    cont = (recon[:, 0] - last_pose).pow(2).sum() / b
    kl = gaussian_kl(mu, logvar).sum() / b
    loss = rec + lambda_v * cont + beta * kl
    return loss, {"recon": rec.item(), "cont": cont.item(), "kl": kl.item()}


def pairwise_sq_dist(x: torch.Tensor) -> torch.Tensor:
    """``[B, K, ...]`` -> ``[B, K, K]`` squared L2 distances between the flattened samples.

    Gram form ``|x_i|^2 + |x_j|^2 - 2 x_i.x_j`` (memory ``B K^2``, not ``B K^2 T V`` as with explicit
    differences), clamped at 0, with the diagonal set to exactly 0 (so no gradient flows through it).
    """
    flat = x.reshape(x.shape[0], x.shape[1], -1)
    sq = flat.pow(2).sum(-1)
    d2 = sq[:, :, None] + sq[:, None, :] - 2.0 * flat @ flat.transpose(1, 2)
    eye = torch.eye(x.shape[1], dtype=torch.bool, device=x.device)
    return d2.clamp(min=0.0).masked_fill(eye, 0.0)


# ---------------------------------------------------------------- DLow (thesis ch. 9, digest 9.1 items 4-5)


def dlow_kl(a: torch.Tensor, b: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """Mean over contexts and maps of ``KL(N(b_k, diag(a_k^2)) || N(0, I))`` for diagonal ``A_k = diag(a_k)``.

    ``KL_k = 0.5 * sum_d (a_d^2 + b_d^2 - 1 - log a_d^2)`` (``eps`` inside the log); the mean over ``k``
    (not the sum) is used, so ``beta`` does not scale with ``K``.

    Args:
        a, b: ``[B, K, n_z]`` diagonal scales (raw, may be negative) and offsets.
    Returns:
        Scalar.
    """
    kl = 0.5 * torch.sum(a.pow(2) + b.pow(2) - 1.0 - torch.log(a.pow(2) + eps), dim=-1)
    return kl.mean()


def diversity_energy(x: torch.Tensor, sigma_d: float) -> torch.Tensor:
    """``E_d = 1 / (K (K - 1)) * sum_i sum_{j != i} exp(-D^2(x_i, x_j) / sigma_d)``, mean over contexts.

    Args:
        x: ``[B, K, T, V]`` samples; sigma_d: RBF scale in meters^2 (20 for HumanEva-I).
    Returns:
        Scalar in ``[0, 1]`` (lower = more diverse).
    """
    k = x.shape[1]
    kernel = torch.exp(-pairwise_sq_dist(x) / sigma_d)
    off = kernel.sum(dim=(1, 2)) - kernel.diagonal(dim1=1, dim2=2).sum(-1)
    return (off / (k * (k - 1))).mean()


def recon_energy(x: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """``E_r = min_k D^2(x_k, xhat)``: best-of-K squared L2 over the whole ``T * V`` trajectory, mean over B.

    Args:
        x: ``[B, K, T, V]`` samples; gt: ``[B, T, V]`` ground-truth futures.
    Returns:
        Scalar, meters^2.
    """
    d2 = (x - gt[:, None]).pow(2).flatten(2).sum(-1)
    return d2.min(dim=1).values.mean()


# ---------------------------------------------------------------- DSF (thesis ch. 8, digest 8.1 items 4-8)


def quality_radius(nz: int, rho: float = 0.9) -> float:
    """``R = sqrt(chi2.ppf(rho, n_z))``: the radius holding a fraction ``rho`` of ``N(0, I_{n_z})``."""
    from scipy.stats import chi2

    return math.sqrt(float(chi2.ppf(rho, df=nz)))


def dpp_quality(z: torch.Tensor, radius: float, omega: float = 1.0) -> torch.Tensor:
    """Latent-space quality ``r_i = omega`` if ``||z_i|| <= R`` else ``omega * exp(-z_i^T z_i + R^2)``.

    Args:
        z: ``[B, N, n_z]`` latent codes.
    Returns:
        ``[B, N]`` qualities in ``(0, omega]``.
    """
    sq = z.pow(2).sum(-1)
    return omega * torch.exp(-torch.clamp(sq - radius**2, min=0.0))


def dpp_kernel(x: torch.Tensor, z: torch.Tensor, scale: float, radius: float, omega: float = 1.0) -> torch.Tensor:
    """The DPP L-ensemble ``L = Diag(r) S Diag(r)`` with ``S_ij = exp(-k d^2(x_i, x_j))``, in float64.

    float64 because ``(L + I)^{-1}`` and the log-determinants of near-duplicate sets lose precision in float32.

    Args:
        x: ``[B, N, T, V]`` decoded trajectories; z: ``[B, N, n_z]`` their latents.
        scale: ``k`` (1 / meters^2); radius: ``R`` of :func:`quality_radius`; omega: base quality.
    Returns:
        ``[B, N, N]`` float64 kernel.
    """
    s = torch.exp(-scale * pairwise_sq_dist(x.double()))
    r = dpp_quality(z.double(), radius, omega)
    return r[:, :, None] * s * r[:, None, :]


def expected_cardinality(kernel: torch.Tensor) -> torch.Tensor:
    """``E[|Y|] = tr(I - (L + I)^{-1}) = sum_n lambda_n / (lambda_n + 1)`` per batch item: ``[B, N, N]`` -> ``[B]``.

    Uses a Cholesky factorization of ``L + I`` (eigenvalues >= 1, always well conditioned).
    """
    n = kernel.shape[-1]
    eye = torch.eye(n, dtype=kernel.dtype, device=kernel.device)
    chol = torch.linalg.cholesky(kernel + eye)
    inv = torch.cholesky_inverse(chol)
    return n - inv.diagonal(dim1=-2, dim2=-1).sum(-1)


def dpp_diversity_loss(kernel: torch.Tensor) -> torch.Tensor:
    """``L_diverse = -E[|Y|]``, mean over the batch (scalar, float64)."""
    return -expected_cardinality(kernel).mean()
