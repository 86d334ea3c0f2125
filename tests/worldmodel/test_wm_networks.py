"""Shapes and exact equivalences of the VAE, MDN-RNN and controller."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.distributions import Categorical, Independent, MixtureSameFamily, Normal

from vpopt.worldmodel import (
    MDRNN,
    VAE,
    Controller,
    encode_mean,
    gmm_nll,
    mdrnn_loss,
    population_actions,
    to_float_images,
    vae_loss,
)


def test_vae_shapes_and_layers():
    torch.manual_seed(0)
    vae = VAE()
    x = torch.rand(5, 3, 64, 64)
    with torch.no_grad():
        recon, mu, log_sigma = vae(x, generator=torch.Generator().manual_seed(0))
    assert recon.shape == (5, 3, 64, 64) and mu.shape == log_sigma.shape == (5, 32)
    assert float(recon.min()) >= 0.0 and float(recon.max()) <= 1.0
    assert vae.encoder(x).shape == (5, 1024)
    channels = [m.out_channels for m in vae.encoder if isinstance(m, torch.nn.Conv2d)]
    assert channels == [32, 64, 128, 256]
    deconv = [(m.in_channels, m.out_channels, m.kernel_size[0])
              for m in vae.decoder if isinstance(m, torch.nn.ConvTranspose2d)]
    assert deconv == [(1024, 128, 5), (128, 64, 5), (64, 32, 6), (32, 3, 6)]


def test_vae_loss_formula():
    x = torch.rand(2, 3, 64, 64)
    recon = torch.rand(2, 3, 64, 64)
    mu, log_sigma = torch.randn(2, 32), 0.1 * torch.randn(2, 32)
    parts = vae_loss(recon, x, mu, log_sigma)
    q = Normal(mu, log_sigma.exp())
    kl = torch.distributions.kl_divergence(q, Normal(torch.zeros(32), torch.ones(32))).sum(1)
    assert torch.allclose(parts["kl"], kl.mean(), rtol=1e-5)
    assert torch.allclose(parts["recon"], ((recon - x) ** 2).sum((1, 2, 3)).mean())
    assert torch.allclose(parts["loss"], parts["recon"] + parts["kl"])


def test_image_conversion_and_encode_mean():
    u8 = np.random.default_rng(0).integers(0, 256, (2, 3, 3, 64, 64), dtype=np.uint8)
    as_float = to_float_images(u8[0])
    assert as_float.dtype == torch.float32 and float(as_float.max()) <= 1.0
    with pytest.raises(ValueError, match="lie in"):
        to_float_images(u8[0].astype(np.float32))  # 0..255 floats are refused
    with pytest.raises(ValueError, match="shape"):
        to_float_images(u8[0, :, :, :32])
    torch.manual_seed(0)
    vae = VAE()
    mu = encode_mean(vae, u8, batch_size=4)
    assert mu.shape == (2, 3, 32) and mu.dtype == np.float32
    same = encode_mean(vae, u8.reshape(6, 3, 64, 64).astype(np.float32) / 255.0)
    np.testing.assert_allclose(mu.reshape(6, 32), same, atol=1e-5)
    assert vae.training  # mode restored


def test_mdrnn_shapes():
    torch.manual_seed(0)
    model = MDRNN()
    assert model.head.linear.out_features == 327 and model.rnn.input_size == 35
    z, a = torch.randn(32, 4, 32), torch.randn(32, 4, 3)
    with torch.no_grad():
        out, hs, (h_n, c_n) = model(z, a)
    assert out.mus.shape == out.log_sigmas.shape == (32, 4, 5, 32)
    assert out.log_pi.shape == (32, 4, 5) and out.reward.shape == out.done_logit.shape == (32, 4)
    assert hs.shape == (32, 4, 256) and h_n.shape == c_n.shape == (1, 4, 256)
    assert torch.allclose(out.log_pi.exp().sum(-1), torch.ones(32, 4))
    assert float(out.log_sigmas.min()) >= -7.0 and float(out.log_sigmas.max()) <= 2.0


def test_cell_stepped_equals_lstm_and_shares_weights():
    torch.manual_seed(0)
    model = MDRNN()
    cell = model.cell()
    assert cell.lstm_cell.weight_ih is model.rnn.weight_ih_l0
    assert cell.lstm_cell.bias_hh is model.rnn.bias_hh_l0 and cell.head is model.head
    z, a = torch.randn(9, 3, 32), torch.randn(9, 3, 3)
    with torch.no_grad():
        model.rnn.bias_hh_l0.add_(0.3)  # a change made through the MDRNN reaches the cell
        out, hs, _ = model(z, a)
        state = cell.initial_state(3)
        for t in range(9):
            step, state = cell(z[t], a[t], state)
            assert torch.allclose(state[0], hs[t], atol=1e-6)
            assert torch.allclose(step.mus, out.mus[t], atol=1e-5)
            assert torch.allclose(step.log_pi, out.log_pi[t], atol=1e-5)
            assert torch.allclose(step.reward, out.reward[t], atol=1e-5)
        h, _ = cell.step(z[0], a[0])
        assert torch.allclose(h, hs[0], atol=1e-6)


def test_gmm_nll_matches_torch_distributions():
    g = torch.Generator().manual_seed(3)
    mus = torch.randn(4, 2, 5, 6, generator=g)
    log_sigmas = 0.5 * torch.randn(4, 2, 5, 6, generator=g)
    log_pi = torch.log_softmax(torch.randn(4, 2, 5, generator=g), -1)
    x = torch.randn(4, 2, 6, generator=g)
    mix = MixtureSameFamily(Categorical(logits=log_pi),
                            Independent(Normal(mus, log_sigmas.exp()), 1))
    assert torch.allclose(gmm_nll(x, mus, log_sigmas, log_pi), -mix.log_prob(x), atol=1e-5)
    far = gmm_nll(x + 1e4, mus, log_sigmas, log_pi)  # logsumexp: huge but finite
    assert torch.isfinite(far).all()


def test_mdrnn_loss_mask_and_terms():
    torch.manual_seed(0)
    model = MDRNN(latent_dim=4, hidden=8, n_gaussians=2)
    out, _, _ = model(torch.randn(5, 2, 4), torch.randn(5, 2, 3))
    nxt, r, d = torch.randn(5, 2, 4), torch.randn(5, 2), torch.zeros(5, 2)
    mask = torch.ones(5, 2)
    mask[-1] = 0
    nxt_bad = nxt.clone()
    nxt_bad[-1] = 1e3  # masked-out targets must not matter
    full = mdrnn_loss(out, nxt, r, d, mask)
    assert torch.allclose(full["gmm"], mdrnn_loss(out, nxt_bad, r, d, mask)["gmm"])
    nll = gmm_nll(nxt, out.mus, out.log_sigmas, out.log_pi)
    assert torch.allclose(full["gmm"], nll[:-1].mean())
    assert torch.allclose(full["loss"], full["gmm"] + full["mse"] + full["bce"])


def test_controller_params_and_population():
    ctrl = Controller(max_step=0.05)
    assert ctrl.n_params == 867 == sum(p.numel() for p in ctrl.parameters())
    rng = np.random.default_rng(0)
    flat = rng.normal(size=867)
    ctrl.set_flat(flat)
    np.testing.assert_allclose(ctrl.get_flat(), flat, rtol=1e-6)
    flat[:] = 0.0  # the model must not alias the caller's array
    assert np.abs(ctrl.get_flat()).sum() > 0
    pop = torch.as_tensor(rng.normal(size=(4, 867)) * 0.1)
    x = torch.randn(4, 6, 288)
    acts = population_actions(pop, x, max_step=0.05)
    assert acts.shape == (4, 6, 3) and float(acts.abs().max()) <= 0.05 + 1e-7
    for p in range(4):
        ctrl.set_flat(pop[p])
        with torch.no_grad():
            expected = ctrl(x[p, :, :32], x[p, :, 32:])
        assert torch.allclose(acts[p], expected, atol=1e-6)
    with pytest.raises(ValueError, match="867"):
        ctrl.set_flat(np.zeros(866))
    with pytest.raises(ValueError, match="params"):
        population_actions(pop[:3], x, max_step=0.05)
