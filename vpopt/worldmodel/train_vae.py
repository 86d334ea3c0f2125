"""VAE training on rollout frames with the paper's schedule, and decoder-collapse detection.

Frames stay uint8 in memory and are converted to float per batch. Randomness comes only
from ``seed``: weight init (``seeded_init``), the per-epoch shuffle and the training
``eps`` (one generator), the held-out ``eps`` (a second generator, re-seeded at every
evaluation so held-out losses of different epochs are comparable). With
``torch.set_num_threads(1)`` the same data and seed give bit-identical weights.

Collapse: measured on the reaching scene (100 rollouts, 4 epochs, plain ELBO), both lr 1e-3
and 3e-4 at batch 64 left the VAE at the mean image (KL 0.03-0.5 nats, reconstruction error
above the mean image's). World Models' KL tolerance (``budget.vae_kl_tolerance``, 0.5 free
nats per latent dim, as in Ha & Schmidhuber's code) at the paper's lr 1e-3 and batch 16
trained: after 3 epochs of 3,000 frames the reconstruction error was 53% of the
mean image's and 32 latent dims were active (``docs/objective.md``). ``check_vae_collapse``
catches the collapsed state after training: the
reconstructions are no better than the mean image AND the latent carries nothing (KL ~ 0,
or no latent dim whose mean varies across frames).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from vpopt.worldmodel.compute import autocast
from vpopt.worldmodel.fitting import (
    MeanMeter,
    Progress,
    Schedule,
    TrainingBudget,
    fit,
    generator,
    seeded_init,
)
from vpopt.worldmodel.vae import VAE, to_float_images, vae_loss


class VAECollapseError(ValueError):
    """The trained VAE ignores its latent (KL ~ 0, reconstructions ~ the mean image)."""

    def __init__(self, message: str, stats: dict[str, float]) -> None:
        super().__init__(message)
        self.stats = stats
        #: set by ``train_vae``: the training history and the (best) model, for the run's log
        self.history: dict[str, Any] | None = None
        self.model: VAE | None = None


def flat_frames(frames: Any, channels: int = 3, size: int = 64) -> np.ndarray:
    """``(..., C, size, size)`` frames (e.g. ``(R, T, 3, 64, 64)`` uint8) -> ``(N, C, size, size)``
    numpy view, dtype kept. Raises ``ValueError`` for another shape or no frames."""
    arr = frames.numpy() if isinstance(frames, torch.Tensor) else np.asarray(frames)
    if arr.ndim < 4 or arr.shape[-3:] != (channels, size, size):
        raise ValueError(f"frames must be (..., {channels}, {size}, {size}), got {arr.shape}")
    flat = arr.reshape((-1, channels, size, size))
    if flat.shape[0] == 0:
        raise ValueError("no frames given")
    return flat


def _mean_image(frames: np.ndarray, batch: int) -> torch.Tensor:
    total = torch.zeros(frames.shape[1:], dtype=torch.float64)
    for i in range(0, frames.shape[0], batch):
        total += to_float_images(frames[i:i + batch], frames.shape[1]).sum(0, dtype=torch.float64)
    return (total / frames.shape[0]).to(torch.float32)


def vae_collapse_stats(model: VAE, frames: Any, batch_size: int = 256, seed: int = 0,
                       active_variance: float = 0.01) -> dict[str, float]:
    """Diagnostics on ``frames``, reproducible (``eps`` from a generator seeded by ``seed``).

    ``kl_per_image``: mean KL(q(z|x) || N(0, I)) in nats; ``recon_error``: mean per-image
    summed squared error of the reconstruction from a SAMPLED ``z`` (what the decoder is
    trained on: early in training a decoder can do well on ``z ~ q`` but badly at the
    atypical point ``z = mu``); ``mean_image_error``: the same error for predicting the
    frames' mean image every time; ``relative_error``: their ratio; ``active_units``: the
    number of latent dims whose mean ``mu_l`` varies across frames with variance above
    ``active_variance`` (Burda et al. 2016), 0 when the encoder carries nothing;
    ``max_mu_variance``: the largest such variance.
    """
    x_all = flat_frames(frames, model.config["channels"], model.image_size)
    mean_img = _mean_image(x_all, batch_size)
    gen = generator(seed, 4)
    meter, mus = MeanMeter(), []
    was_training = model.training
    model.eval()
    try:
        with torch.no_grad():
            for i in range(0, x_all.shape[0], batch_size):
                x = to_float_images(x_all[i:i + batch_size], x_all.shape[1])
                recon, mu, log_sigma = model(x, generator=gen)
                parts = vae_loss(recon, x, mu, log_sigma)
                base = (x - mean_img).pow(2).flatten(1).sum(1).mean()
                meter.add({"kl": parts["kl"], "recon": parts["recon"], "base": base}, len(x))
                mus.append(mu)
    finally:
        model.train(was_training)
    m = meter.means()
    var = torch.cat(mus).var(0, unbiased=False)
    return {"kl_per_image": m["kl"], "recon_error": m["recon"], "mean_image_error": m["base"],
            "relative_error": m["recon"] / max(m["base"], 1e-12),
            "active_units": float((var > active_variance).sum()),
            "max_mu_variance": float(var.max()), "n_frames": float(meter.count)}


def check_vae_collapse(model: VAE, frames: Any, lr: float | None = None,
                       kl_threshold: float = 0.5, margin: float = 0.05,
                       min_active_units: int = 1, seed: int = 0) -> dict[str, float]:
    """Raise ``VAECollapseError`` if the VAE has collapsed on ``frames``; else return the stats.

    Collapsed = the reconstruction error (sampled ``z``) is no better than ``(1 - margin)``
    times the mean-image error AND the latent carries nothing: the mean KL per image is
    below ``kl_threshold`` nats, OR fewer than ``min_active_units`` latent dims are active.
    The second test catches a dead model whose KL is not ~0 only because its ``sigma``
    shrank while ``mu`` stayed constant (seen after one short epoch).
    """
    s = vae_collapse_stats(model, frames, seed=seed)
    no_kl = s["kl_per_image"] < kl_threshold
    no_units = s["active_units"] < min_active_units
    if s["relative_error"] > 1.0 - margin and (no_kl or no_units):
        lr_txt = "unknown" if lr is None else f"{lr:g}"
        raise VAECollapseError(
            f"VAE collapsed (dead decoder): mean KL {s['kl_per_image']:.3g} nats/image "
            f"(threshold {kl_threshold:g}), {int(s['active_units'])} active latent dims "
            f"(need {min_active_units}), and reconstruction error {s['recon_error']:.4g} is "
            f"{s['relative_error']:.1%} of the mean-image error {s['mean_image_error']:.4g} "
            f"(not {margin:.0%} better) on {int(s['n_frames'])} frames; lr={lr_txt}. "
            "The reconstructions ignore the latent, so a controller trained on it would "
            "see nothing. Keep budget.vae_kl_tolerance at 0.5 (0 collapsed here), use a "
            "smaller vae_batch for more steps, or train more epochs (a VAE starts out in "
            "this state); smoke runs pass check_collapse=False.",
            s)
    return s


def _memory_format(precision: str, kernels: str) -> torch.memory_format:
    """The images' layout: ``channels_last`` for bf16 and for the fast kernels (oneDNN's
    layout on a CPU)."""
    fast = precision == "bf16" or kernels == "fast"
    return torch.channels_last if fast else torch.contiguous_format


def _vae_epoch(model: VAE, frames: np.ndarray, batch: int, gen: torch.Generator,
               optimizer: torch.optim.Optimizer | None,
               kl_tolerance: float = 0.0, precision: str = "fp32",
               kernels: str = "reference") -> dict[str, float]:
    """One pass over ``frames``: shuffled and trained if ``optimizer``, else evaluated.

    ``precision="bf16"``: the forward pass under bf16 autocast on ``channels_last``
    images; the loss, the gradients' accumulation and the weights stay fp32.
    ``kernels``: ``vpopt.worldmodel.vae``'s module doc.
    """
    n = frames.shape[0]
    order = torch.randperm(n, generator=gen).numpy() if optimizer is not None else np.arange(n)
    meter = MeanMeter()
    fmt = _memory_format(precision, kernels)
    for i in range(0, n, batch):
        x = to_float_images(frames[order[i:i + batch]], frames.shape[1])
        with autocast(torch.device("cpu"), precision):
            recon, mu, log_sigma = model(x.contiguous(memory_format=fmt), generator=gen,
                                         kernels=kernels)
        parts = vae_loss(recon.float(), x, mu.float(), log_sigma.float(), kl_tolerance)
        if optimizer is not None:
            optimizer.zero_grad(set_to_none=True)
            parts["loss"].backward()
            optimizer.step()
        meter.add(parts, len(x))
    return meter.means()


def ramped_batch(budget: TrainingBudget, epoch: int, optimizer: torch.optim.Optimizer) -> int:
    """The minibatch of (1-based) ``epoch`` under the budget's batch ramp: ``vae_batch``
    before ``vae_ramp_epoch``, ``vae_ramp_batch`` from it on (0: never). At the ramp the
    learning rate is multiplied by ``vae_ramp_lr / vae_lr``, so a plateau halving before
    it carries over.

    Why a ramp: the VAE first sits at the mean image and leaves it after a number of
    *steps*, not images (measured, one view's 100 rollouts: batch 16 left it within two
    epochs, batch 64 at lr 2e-3 only in the eighth), while a large batch runs more
    images a second afterwards (worse per image, better per second:
    ``benchmarks/bench_training.py``, docs/signal.md)."""
    ramp = getattr(budget, "vae_ramp_epoch", 0)
    if not ramp or epoch < ramp:
        return budget.vae_batch
    if epoch == ramp:
        for group in optimizer.param_groups:
            group["lr"] *= budget.vae_ramp_lr / budget.vae_lr
    return budget.vae_ramp_batch


def train_vae(frames_train: Any, frames_heldout: Any, budget: TrainingBudget, seed: int,
              progress: Progress | None = None, *, latent_dim: int = 32,
              check_collapse: bool = True, eval_batch: int = 256,
              precision: str = "fp32", kernels: str = "reference"
              ) -> tuple[VAE, dict[str, Any]]:
    """Train a ``VAE`` on ``frames_train``, early-stopped on ``frames_heldout``.

    Frames: uint8 ``(..., 3, 64, 64)`` (e.g. ``(R, T, 3, 64, 64)``), split by rollout by the
    caller. Uses ``budget.vae_lr``, ``vae_batch``, ``vae_epochs``, ``vae_kl_tolerance``,
    ``lr_patience`` and ``stop_patience`` (see ``fitting``); ``precision`` "bf16" trains
    under bf16 autocast (see ``_vae_epoch``), ``kernels`` "fast" with the fast kernels
    (``vpopt.worldmodel.vae``). Returns the best-held-out model
    (eval mode) and the history of ``fitting.fit`` plus ``n_train``, ``n_heldout`` and
    ``collapse`` (the diagnostics on the held-out frames). Raises ``VAECollapseError`` if
    the model collapsed (with ``check_collapse``); the error's ``stats``, ``history`` and
    ``model`` carry the diagnostics. Short runs (e.g. the ``smoke`` preset's one epoch) are
    expected to trip it: pass ``check_collapse=False`` there (the stats are still recorded).
    """
    train, held = flat_frames(frames_train), flat_frames(frames_heldout)
    ramps = getattr(budget, "vae_ramp_epoch", 0) > 0
    for key in ("vae_batch", "vae_ramp_batch") if ramps else ("vae_batch",):
        if getattr(budget, key) > train.shape[0]:
            raise ValueError(f"budget.{key} ({getattr(budget, key)}) exceeds the "
                             f"{train.shape[0]} training frames")
    schedule = Schedule(budget.vae_lr, budget.vae_epochs, budget.vae_batch,
                        budget.lr_patience, budget.stop_patience,
                        fused_adam=kernels == "fast")
    with seeded_init(seed):
        model = VAE(latent_dim=latent_dim, channels=train.shape[1])
    if precision == "bf16":
        model = model.to(memory_format=torch.channels_last)
    elif kernels == "fast":  # the decoder's fast forms build their weights each step
        model.encoder.to(memory_format=torch.channels_last)
    train_gen = generator(seed, 1)
    # the same (KL-tolerant) objective is trained and early-stopped on
    tol = budget.vae_kl_tolerance

    def evaluate() -> dict[str, float]:
        return _vae_epoch(model, held, eval_batch, generator(seed, 2), None, tol, precision,
                          kernels)

    batch = [schedule.batch]

    def before_epoch(epoch: int, opt: torch.optim.Optimizer) -> None:
        batch[0] = ramped_batch(budget, epoch, opt)

    def train_epoch(opt: torch.optim.Optimizer) -> dict[str, float]:
        return _vae_epoch(model, train, batch[0], train_gen, opt, tol, precision, kernels)

    history = fit("VAE", model, train_epoch, evaluate, schedule, progress, before_epoch)
    history.update(n_train=int(train.shape[0]), n_heldout=int(held.shape[0]),
                   precision=precision, kernels=kernels)
    if ramps:
        history["ramp"] = {"epoch": budget.vae_ramp_epoch, "batch": budget.vae_ramp_batch,
                           "lr_factor": budget.vae_ramp_lr / budget.vae_lr}
    model = model.to(memory_format=torch.contiguous_format)
    if not check_collapse:
        history["collapse"] = vae_collapse_stats(model, held, seed=seed)
        return model, history
    try:
        history["collapse"] = check_vae_collapse(model, held, lr=budget.vae_lr, seed=seed)
    except VAECollapseError as err:
        err.history, err.model = history, model
        raise
    return model, history
