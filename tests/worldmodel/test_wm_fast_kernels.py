"""The fast VAE kernels compute the reference model's function, gradients included."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from vpopt.objective.budget import VAE_KERNELS, get_budget
from vpopt.worldmodel import vae as vae_module
from vpopt.worldmodel.train_vae import train_vae
from vpopt.worldmodel.vae import VAE, subpixel_transposed_conv, vae_loss


def test_the_budget_lists_the_models_kernels():
    assert VAE_KERNELS == vae_module.KERNELS


@pytest.mark.parametrize("c_in,c_out,k,n", [(64, 32, 6, 13), (32, 3, 6, 30), (8, 5, 4, 7)])
def test_subpixel_form_equals_the_transposed_convolution(c_in, c_out, k, n):
    torch.manual_seed(0)
    layer = nn.ConvTranspose2d(c_in, c_out, k, stride=2)
    x = torch.randn(3, c_in, n, n)
    want, got = layer(x), subpixel_transposed_conv(layer, x)
    assert got.shape == want.shape == (3, c_out, 2 * (n - 1) + k, 2 * (n - 1) + k)
    assert torch.allclose(got, want, atol=1e-5)


def test_subpixel_form_refuses_an_odd_kernel():
    with pytest.raises(ValueError, match="even kernel"):
        subpixel_transposed_conv(nn.ConvTranspose2d(4, 4, 5, stride=2), torch.zeros(1, 4, 3, 3))


def test_fast_training_step_matches_the_reference_to_rounding():
    torch.manual_seed(1)
    model = VAE()
    x = torch.rand(6, 3, 64, 64)
    grads, outs = {}, {}
    for kernels in VAE_KERNELS:
        model.zero_grad()
        fmt = torch.channels_last if kernels == "fast" else torch.contiguous_format
        net = model.to(memory_format=fmt)
        recon, mu, log_sigma = net(x.contiguous(memory_format=fmt),
                                   generator=torch.Generator().manual_seed(3), kernels=kernels)
        vae_loss(recon, x, mu, log_sigma, 0.5)["loss"].backward()
        outs[kernels] = recon.detach()
        grads[kernels] = {n: p.grad.clone() for n, p in net.named_parameters()}
    assert torch.allclose(outs["fast"], outs["reference"], atol=1e-5)
    for name, g in grads["reference"].items():
        scale = g.abs().max().item() + 1e-12
        assert (grads["fast"][name] - g).abs().max().item() <= 1e-3 * scale, name


def test_unknown_kernels_are_refused():
    with pytest.raises(ValueError, match="allowed: reference, fast"):
        VAE().decode(torch.zeros(1, 32), kernels="turbo")
    with pytest.raises(ValueError, match="budget.vae_kernels must be one of reference, fast"):
        get_budget("standard", vae_kernels="turbo")


def test_fast_training_is_reproducible_and_learns():
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (3, 8, 3, 64, 64), dtype=np.uint8)
    budget = get_budget("smoke", vae_epochs=2, vae_batch=8, vae_kernels="fast")
    runs = [train_vae(frames[:2], frames[2:], budget, seed=4, check_collapse=False,
                      kernels="fast", eval_batch=8) for _ in range(2)]
    (m1, h1), (m2, _) = runs
    for p, q in zip(m1.state_dict().values(), m2.state_dict().values(), strict=True):
        assert torch.equal(p, q)
    assert h1["kernels"] == "fast" and m1.encoder[0].weight.is_contiguous()
    assert h1["epochs"][-1]["train_loss"] < h1["epochs"][0]["train_loss"]


def test_the_batch_ramp_switches_batch_and_learning_rate():
    rng = np.random.default_rng(1)
    frames = rng.integers(0, 256, (3, 8, 3, 64, 64), dtype=np.uint8)
    budget = get_budget("smoke", vae_epochs=3, vae_batch=4, vae_lr=1e-3, lr_patience=9,
                        stop_patience=9, vae_ramp_epoch=2, vae_ramp_batch=16,
                        vae_ramp_lr=4e-3)
    _, hist = train_vae(frames[:2], frames[2:], budget, seed=0, check_collapse=False,
                        eval_batch=8)
    # the ramp multiplies the lr before epoch 2 starts (fit's before_epoch), so it is recorded
    assert [e["lr"] for e in hist["epochs"]] == pytest.approx([1e-3, 4e-3, 4e-3])
    assert hist["ramp"] == {"epoch": 2, "batch": 16, "lr_factor": pytest.approx(4.0)}


@pytest.mark.parametrize("override,match", [
    ({"vae_ramp_epoch": 5}, "a ramp after the last epoch never starts"),
    ({"vae_ramp_epoch": 1, "vae_ramp_batch": 0}, "vae_ramp_batch must be a positive"),
    ({"vae_ramp_lr": -1.0}, "vae_ramp_lr must be > 0")])
def test_a_ramp_that_makes_no_sense_is_refused(override, match):
    with pytest.raises(ValueError, match=match):
        get_budget("standard", **override)
