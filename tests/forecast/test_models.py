"""CVAE / DSF / DLow modules: shapes for any pose size, seeded determinism, bad input errors."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from anima.forecast.cvae import CVAEArch, MotionCVAE
from anima.forecast.dlow import DLowArch, DLowQNet, dlow_latents
from anima.forecast.dsf import DSFArch, DSFNet


def _cvae(v=9, residual=True, seed=0):
    torch.manual_seed(seed)
    return MotionCVAE(CVAEArch(v, nz=8, hidden=16, mlp=(24,), dec_mlp=(20,), residual=residual))


@pytest.mark.parametrize("v", [6, 9, 48])
def test_cvae_shapes_any_pose_dim(v):
    m = _cvae(v)
    past, fut = torch.randn(3, 4, v), torch.randn(3, 7, v)
    recon, mu, logvar = m(past, fut)
    assert recon.shape == (3, 7, v) and mu.shape == (3, 8) and logvar.shape == (3, 8)
    assert m.sample(past, 5, 7).shape == (3, 5, 7, v)


def test_sampling_is_deterministic_with_a_seed():
    m = _cvae(residual=False)  # the residual head starts at zero, which hides the latent
    past = torch.randn(2, 4, 9)
    a = m.sample(past, 4, 6, torch.Generator().manual_seed(3))
    b = m.sample(past, 4, 6, torch.Generator().manual_seed(3))
    c = m.sample(past, 4, 6, torch.Generator().manual_seed(4))
    assert torch.equal(a, b) and not torch.equal(a, c)


def test_fused_decoder_matches_grucell():
    m = _cvae(residual=False)
    h_x, z, last = torch.randn(2, 16), torch.randn(2, 8), torch.randn(2, 9)
    got = m.decode(h_x, z, last, 3)
    state, y, ref = m.dec_init(h_x), last, []
    for _ in range(3):
        state = m.dec_cell(torch.cat([h_x, z, y], 1), state)
        y = m.dec_head(m.dec_out(state))
        ref.append(y)
    torch.testing.assert_close(got, torch.stack(ref, 1), rtol=1e-5, atol=1e-6)


def test_residual_decoder_starts_by_holding_the_last_pose():
    m = _cvae()
    past = torch.randn(2, 4, 9)
    out = m.sample(past, 3, 5)
    torch.testing.assert_close(out, past[:, -1][:, None, None].expand_as(out))


def test_bad_input_is_a_clear_error():
    m = _cvae()
    with pytest.raises(ValueError, match=r"past motion must be \[B, T, 9\]"):
        m.encode_past(torch.randn(2, 4, 10))
    bad = torch.randn(2, 4, 9)
    bad[0, 1, 2] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        m.sample(bad, 2, 3)
    with pytest.raises(ValueError, match="pose vectors"):
        DLowQNet(DLowArch(9, nz=8, k=3, hidden=16, mlp=8))(torch.randn(2, 4, 5))


def test_dlow_and_dsf_shapes_and_init():
    q = DLowQNet(DLowArch(9, nz=8, k=5, hidden=16, mlp=8))
    a, b = q(torch.randn(2, 4, 9))
    assert a.shape == b.shape == (2, 5, 8)
    assert torch.allclose(a.mean(), torch.tensor(1.0), atol=0.2)  # maps start near the identity scale
    z = dlow_latents(a, b, torch.zeros(2, 8))
    torch.testing.assert_close(z, b)
    dsf = DSFNet(DSFArch(9, nz=8, n=6, hidden=16, mlp=8))
    codes = dsf(torch.randn(2, 4, 9))
    assert codes.shape == (2, 6, 8)
    assert codes[0].std() > 0.5  # distinct starting codes, not a symmetric saddle


def test_module_is_reusable_as_policy_component():
    m = _cvae()
    assert isinstance(m, nn.Module) and m.nz == 8
    h_x = m.encode_past(torch.randn(1, 4, 9))
    out = m.decode(h_x, torch.zeros(1, 8), torch.zeros(1, 9), t_pred=2)
    assert out.shape == (1, 2, 9)
