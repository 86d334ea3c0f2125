"""VAE / MDN-RNN training: loss goes down, schedule, determinism, collapse detection."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from vpopt.worldmodel import (
    VAE,
    Controller,
    SequenceSet,
    VAECollapseError,
    check_vae_collapse,
    encode_mean,
    population_actions,
    terminal_flags,
    train_mdrnn,
    train_vae,
    vae_collapse_stats,
)
from vpopt.worldmodel.fitting import Schedule, fit


@pytest.fixture(scope="module")
def trained_vae(blobs, tiny_budget):
    calls = []
    budget = tiny_budget(vae_epochs=3, vae_batch=16)
    model, history = train_vae(blobs["train"]["frames"], blobs["heldout"]["frames"], budget,
                               seed=0, progress=lambda *args: calls.append(args))
    return model, history, calls


@pytest.mark.slow  # trains a VAE (trained_vae, ~18 s)
def test_vae_loss_decreases_and_model_passes_collapse_check(trained_vae, blobs):
    model, history, calls = trained_vae
    epochs = history["epochs"]
    assert len(epochs) == 3 and [c[:2] for c in calls] == [(1, 3), (2, 3), (3, 3)]
    assert epochs[0]["lr"] == 1e-3  # the paper's rate (the Budget default)
    assert epochs[-1]["heldout_loss"] < 0.8 * epochs[0]["heldout_loss"]
    assert epochs[-1]["train_loss"] < epochs[0]["train_loss"]
    for key in ("train_recon", "train_kl", "heldout_recon", "heldout_kl", "seconds"):
        assert key in epochs[0]
    assert history["n_train"] == 320 and history["best_epoch"] >= 1
    assert history["best_heldout_loss"] == min(e["heldout_loss"] for e in epochs)
    assert history["collapse"]["kl_per_image"] > 0.5  # checked inside train_vae, too
    assert history["collapse"]["active_units"] >= 5
    check_vae_collapse(model, blobs["heldout"]["frames"], lr=1e-3)


def _dead_vae(output: float, log_sigma: float = 0.0) -> VAE:
    """Encoder emits a constant mu = 0 and sigma; decoder emits a constant image."""
    vae = VAE()
    with torch.no_grad():
        for head in (vae.fc_mu, vae.fc_log_sigma):
            head.weight.zero_()
            head.bias.zero_()
        vae.fc_log_sigma.bias.fill_(log_sigma)
        last = vae.decoder[-2]
        last.weight.zero_()
        last.bias.fill_(math.log(output / (1.0 - output)))
    return vae


@pytest.mark.parametrize("output", [0.999, 0.12])
def test_collapse_detector_flags_dead_decoder(blobs, output):
    frames = blobs["heldout"]["frames"]
    stats = vae_collapse_stats(_dead_vae(output), frames)
    assert stats["kl_per_image"] < 1e-6 and stats["relative_error"] > 0.95
    assert stats["active_units"] == 0
    with pytest.raises(VAECollapseError, match=r"lr=0\.001") as info:
        check_vae_collapse(_dead_vae(output), frames, lr=1e-3)
    assert isinstance(info.value, ValueError) and info.value.stats["kl_per_image"] < 1e-6


def test_collapse_detector_flags_constant_mu_with_shrunk_sigma(blobs):
    frames = blobs["heldout"]["frames"]
    dead = _dead_vae(0.5, log_sigma=-1.0)  # KL = 16 (e^-2 + 1) ~ 18 nats, mu constant
    stats = vae_collapse_stats(dead, frames)
    assert stats["kl_per_image"] > 10 and stats["active_units"] == 0
    with pytest.raises(VAECollapseError, match="0 active latent dims"):
        check_vae_collapse(dead, frames)
    assert check_vae_collapse(dead, frames, min_active_units=0)["kl_per_image"] > 10


def test_train_vae_raises_when_nothing_was_learned(blobs, tiny_budget):
    frames = blobs["heldout"]["frames"]
    budget = tiny_budget(vae_epochs=1, vae_lr=1e-7)
    with pytest.raises(VAECollapseError, match="collapsed") as info:
        train_vae(frames[:4], frames[4:], budget, seed=0)
    assert info.value.history is not None and len(info.value.history["epochs"]) == 1
    assert isinstance(info.value.model, VAE)


def _state(model):
    return {k: v.clone() for k, v in model.state_dict().items()}


def test_vae_training_is_deterministic(blobs, tiny_budget):
    frames = blobs["train"]["frames"][:3]
    budget = tiny_budget(vae_epochs=2, vae_batch=16)
    runs = [train_vae(frames[:2], frames[2:], budget, seed=s, check_collapse=False)
            for s in (7, 7, 8)]
    a, b, c = (_state(m) for m, _ in runs)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)
    assert runs[0][1]["epochs"][-1]["heldout_loss"] == runs[1][1]["epochs"][-1]["heldout_loss"]


def _linear_dynamics(n_rollouts, n_steps, seed):
    """z_{t+1} = 0.9 z_t + B a_t + noise; r_t = -|z_{t+1}|^2 / L."""
    rng = np.random.default_rng(seed)
    mix = np.random.default_rng(0).normal(size=(3, 8)) * 4.0
    a = rng.uniform(-0.05, 0.05, (n_rollouts, n_steps, 3)).astype(np.float32)
    z = np.zeros((n_rollouts, n_steps, 8), dtype=np.float32)
    z[:, 0] = rng.normal(size=(n_rollouts, 8))
    for t in range(1, n_steps):
        z[:, t] = 0.9 * z[:, t - 1] + a[:, t - 1] @ mix + 0.05 * rng.normal(size=(n_rollouts, 8))
    r = -(np.concatenate([z[:, 1:], z[:, -1:]], 1) ** 2).mean(-1)
    return z, a, r.astype(np.float32)


def test_sequence_windows_targets_and_mask():
    z, a, r = _linear_dynamics(3, 10, seed=0)
    data = SequenceSet(z, a, r, seq_len=4)
    assert len(data) == 3 * 7
    win = data.windows.numpy()
    last = int(np.flatnonzero((win[:, 0] == 2) & (win[:, 1] == 6))[0])
    b = data.batch(torch.tensor([0, last]))
    assert b["latents"].shape == (4, 2, 8) and b["actions"].shape == (4, 2, 3)
    assert b["rewards"].shape == b["dones"].shape == b["mask"].shape == (4, 2)
    np.testing.assert_array_equal(b["next_latents"][:3, 1].numpy(), z[2, 7:10])
    np.testing.assert_array_equal(b["latents"][:, 0].numpy(), z[0, :4])
    assert b["dones"][:, 1].tolist() == [0, 0, 0, 1] and b["mask"][:, 1].tolist() == [1, 1, 1, 0]
    assert b["dones"][:, 0].sum() == 0 and b["mask"][:, 0].sum() == 4
    np.testing.assert_array_equal(terminal_flags(2, 3), [[0, 0, 1], [0, 0, 1]])
    strided = SequenceSet(z, a, r, seq_len=4, stride=4)
    assert strided.windows[:, 1].unique().tolist() == [0, 4, 6]  # last start always kept
    with pytest.raises(ValueError, match="seq_len"):
        SequenceSet(z, a, r, seq_len=11)
    with pytest.raises(ValueError, match="share"):
        SequenceSet(z, a[:, :9], r, seq_len=4)


def test_mdrnn_loss_decreases_and_is_deterministic(tiny_budget):
    z, a, r = _linear_dynamics(12, 50, seed=1)
    zh, ah, rh = _linear_dynamics(4, 50, seed=2)
    budget = tiny_budget(mdrnn_epochs=3, seq_len=32, mdrnn_lr=1e-3)
    calls = []
    model, hist = train_mdrnn(z, a, r, zh, ah, rh, budget, seed=3, hidden=64,
                              progress=lambda *args: calls.append(args))
    ep = hist["epochs"]
    assert len(ep) == 3 and calls[-1][:2] == (3, 3)
    assert hist["n_train_windows"] == 12 * 19 and hist["n_heldout_windows"] == 4 * 19
    assert ep[-1]["heldout_gmm"] < ep[0]["heldout_gmm"] - 1.0
    assert ep[-1]["heldout_loss"] < ep[0]["heldout_loss"]
    assert {"train_mse", "train_bce", "heldout_mse", "heldout_bce"} <= set(ep[0])
    again, _ = train_mdrnn(z, a, r, zh, ah, rh, budget, seed=3, hidden=64)
    assert all(torch.equal(v, again.state_dict()[k]) for k, v in model.state_dict().items())


class _Scripted(torch.nn.Module):
    """A model whose 'training' adds 1 to a counter; held-out losses come from a script."""

    def __init__(self, losses):
        super().__init__()
        self.w = torch.nn.Parameter(torch.zeros(1))
        self.losses = list(losses)

    def train_epoch(self, optimizer):
        with torch.no_grad():
            self.w += 1.0
        return {"loss": 0.0}

    def evaluate(self):
        return {"loss": self.losses.pop(0)}


def test_schedule_halves_lr_stops_early_and_restores_best():
    model = _Scripted([5.0, 4.0, 4.5, 4.2, 4.1, 4.0, 9.0, 9.0, 9.0])
    hist = fit("test", model, model.train_epoch, model.evaluate,
               Schedule(lr=1.0, max_epochs=9, batch=1, lr_patience=2, stop_patience=4))
    lrs = [e["lr"] for e in hist["epochs"]]
    assert lrs == [1.0, 1.0, 1.0, 1.0, 0.5, 0.5]  # halved after bad epochs 3 and 4
    assert [e["improved"] for e in hist["epochs"]] == [True, True] + [False] * 4
    assert hist["stop_reason"] == "early_stop" and hist["best_epoch"] == 2
    assert float(model.w.detach()) == 2.0  # weights of epoch 2 restored
    model = _Scripted([1.0, float("nan")])
    with pytest.raises(FloatingPointError, match="diverged at epoch 2"):
        fit("test", model, model.train_epoch, model.evaluate,
            Schedule(lr=1.0, max_epochs=2, batch=1, lr_patience=1, stop_patience=4))
    with pytest.raises(ValueError, match="lr_patience"):
        Schedule(lr=1.0, max_epochs=2, batch=1, lr_patience=0, stop_patience=4)


@pytest.mark.slow  # trains a VAE (trained_vae, ~18 s)
def test_pipeline_latents_to_population_rollout(trained_vae, blobs, tiny_budget):
    """VAE means -> MDN-RNN -> cell + batched controllers, as the lead's CMA-ES loop does."""
    vae, _, _ = trained_vae
    z_tr = encode_mean(vae, blobs["train"]["frames"])
    z_ho = encode_mean(vae, blobs["heldout"]["frames"])
    tr, ho = blobs["train"], blobs["heldout"]
    mdrnn, _ = train_mdrnn(z_tr, tr["actions"], tr["rewards"], z_ho, ho["actions"],
                           ho["rewards"], tiny_budget(mdrnn_epochs=1, seq_len=8), seed=0)
    cell = mdrnn.cell()
    pop, envs = 3, 2
    params = np.random.default_rng(0).normal(scale=0.1, size=(pop, Controller(0.05).n_params))
    h, c = cell.initial_state(pop * envs)
    mu = torch.from_numpy(z_tr[:pop * envs, 0])
    with torch.no_grad():
        for _ in range(3):
            x = torch.cat([mu, h], -1).view(pop, envs, -1)
            act = population_actions(params, x, max_step=0.05)
            h, c = cell.step(mu, act.reshape(pop * envs, 3), (h, c))
    assert act.shape == (pop, envs, 3) and torch.isfinite(h).all()
