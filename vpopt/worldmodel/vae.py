"""Convolutional VAE of the World Models agent (Ha & Schmidhuber 2018; paper Fig. 2).

Images are ``(N, C, 64, 64)`` floats in [0, 1]; the architecture fixes the 64x64 size.

Encoder: four ``Conv2d(kernel 4, stride 2)`` with ReLU, ``C -> 32 -> 64 -> 128 -> 256``
channels (64 -> 31 -> 14 -> 6 -> 2 pixels), flattened to 1024 = 256 * 2 * 2, then two
linear heads to the latent mean ``mu`` and log standard deviation ``log_sigma``
(``latent_dim`` each).

Decoder: ``Linear(latent_dim -> 1024)`` + ReLU, viewed as ``(1024, 1, 1)``, then transposed
convolutions ``1024 -> 128 (k5) -> 64 (k5) -> 32 (k6) -> C (k6)``, all stride 2, with ReLU
between and a sigmoid at the end (1 -> 5 -> 13 -> 30 -> 64 pixels).

Sampling (paper Eq. 1): ``z = mu + eps * sigma``, ``eps ~ N(0, I)``, ``sigma = exp(log_sigma)``.
The paper's encoder emits ``log sigma^2``; ``log sigma`` is the same quantity halved.

Kernels (``KERNELS``): ``"reference"`` computes every layer with its own module, as every
committed run did. ``"fast"`` computes the same function of the same parameters faster on
a CPU, where torch runs an fp32 transposed convolution through a slow generic path (the
last layer, 3 output channels, at about 5 GFLOP/s here):

- the first transposed convolution, whose input is 1x1, as one matrix product
  ``(N, 1024) @ (1024, 128 * 5 * 5)``;
- each transposed convolution of stride 2 and even kernel ``k = 2Q`` (the last two) as a
  regular ``Q x Q`` convolution to ``4 C_out`` channels and a pixel shuffle ("sub-pixel
  convolution", Shi et al. 2016): output pixel ``(2p + a, 2q + b)`` sums the input at
  ``(p - i, q - j)`` times the kernel tap ``(a + 2i, b + 2j)``, which is a correlation of
  the input, padded by ``Q - 1``, with the flipped taps of phase ``(a, b)``
  (``subpixel_weight``);
- the encoder's weights and activations, and the sub-pixel convolutions', in
  ``channels_last``, oneDNN's layout (the odd-kernel second layer ran faster
  contiguous);
- in training (``train_vae``), torch's fused Adam update.

The sums run in another order, so the two agree to rounding (about 1e-6), not bit for
bit; which one trained a model is part of the run's budget.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

KERNELS = ("reference", "fast")


class VAE(nn.Module):
    """Encoder/decoder of the paper's Fig. 2. ``config`` holds the constructor arguments."""

    #: spatial side of the images the layer sizes accept
    image_size = 64

    def __init__(self, latent_dim: int = 32, channels: int = 3) -> None:
        super().__init__()
        self.config: dict[str, Any] = {"latent_dim": latent_dim, "channels": channels}
        self.latent_dim = latent_dim
        self.encoder = nn.Sequential(
            nn.Conv2d(channels, 32, 4, stride=2), nn.ReLU(),
            nn.Conv2d(32, 64, 4, stride=2), nn.ReLU(),
            nn.Conv2d(64, 128, 4, stride=2), nn.ReLU(),
            nn.Conv2d(128, 256, 4, stride=2), nn.ReLU(),
            nn.Flatten(),
        )
        self.fc_mu = nn.Linear(1024, latent_dim)
        self.fc_log_sigma = nn.Linear(1024, latent_dim)
        self.decoder_fc = nn.Linear(latent_dim, 1024)
        self.decoder = nn.Sequential(
            nn.ConvTranspose2d(1024, 128, 5, stride=2), nn.ReLU(),
            nn.ConvTranspose2d(128, 64, 5, stride=2), nn.ReLU(),
            nn.ConvTranspose2d(64, 32, 6, stride=2), nn.ReLU(),
            nn.ConvTranspose2d(32, channels, 6, stride=2), nn.Sigmoid(),
        )

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``x (N, C, 64, 64)`` -> ``mu (N, L)``, ``log_sigma (N, L)``."""
        h = self.encoder(x)
        return self.fc_mu(h), self.fc_log_sigma(h)

    def decode(self, z: torch.Tensor, kernels: str = "reference") -> torch.Tensor:
        """``z (N, L)`` -> reconstruction ``(N, C, 64, 64)`` in (0, 1); ``kernels`` as in
        the module doc."""
        h = torch.relu(self.decoder_fc(z))
        if kernels == "reference":
            return self.decoder(h.view(z.shape[0], -1, 1, 1))
        if kernels != "fast":
            raise ValueError(f"unknown VAE kernels {kernels!r}; allowed: {', '.join(KERNELS)}")
        first = self.decoder[0]  # ConvTranspose2d(1024, 128, 5) of a 1x1 input: a matmul
        side = first.kernel_size[0]
        y = (h @ first.weight.reshape(first.in_channels, -1)).view(
            z.shape[0], first.out_channels, side, side) + first.bias.view(1, -1, 1, 1)
        for layer in self.decoder[1:]:
            if not isinstance(layer, nn.ConvTranspose2d):
                y = layer(y)
            elif layer.kernel_size[0] % 2 == 0:
                y = subpixel_transposed_conv(layer, y.contiguous(memory_format=torch.channels_last))
            else:  # an odd kernel (the second layer, 5x5 input): torch's own, contiguous
                y = layer(y.contiguous())
        return y

    def forward(
        self, x: torch.Tensor, generator: torch.Generator | None = None,
        kernels: str = "reference",
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``x (N, C, 64, 64)`` -> ``(reconstruction, mu, log_sigma)``.

        ``z = mu + eps * exp(log_sigma)`` (Eq. 1) with ``eps`` drawn from ``generator`` so a
        seeded generator makes training reproducible.
        """
        mu, log_sigma = self.encode(x)
        eps = torch.randn(mu.shape, generator=generator, dtype=mu.dtype, device=mu.device)
        z = mu + eps * log_sigma.exp()
        return self.decode(z, kernels), mu, log_sigma


def subpixel_weight(layer: nn.ConvTranspose2d) -> tuple[torch.Tensor, torch.Tensor]:
    """The ``(4 C_out, C_in, Q, Q)`` weight and ``(4 C_out,)`` bias of the regular
    convolution that, followed by ``pixel_shuffle(2)``, is ``layer`` (stride 2, square
    kernel ``2Q``, no padding; module doc). Built from ``layer``'s parameters, so
    gradients reach them. Channel ``4c + 2a + b`` is output channel ``c`` at phase
    ``(a, b)``, the order ``pixel_shuffle`` reads."""
    w = layer.weight  # (C_in, C_out, 2Q, 2Q), tap t = a + 2q
    c_in, c_out, k, _ = w.shape
    q = k // 2
    w = w.view(c_in, c_out, q, 2, q, 2).flip(2, 4)  # [.., q, a, q, b], q reversed
    w = w.permute(1, 3, 5, 0, 2, 4).reshape(4 * c_out, c_in, q, q)
    return w, layer.bias.repeat_interleave(4)


def subpixel_transposed_conv(layer: nn.ConvTranspose2d, x: torch.Tensor) -> torch.Tensor:
    """``layer(x)`` for a stride-2, even-kernel transposed convolution, as a regular
    convolution and a pixel shuffle: ``x (N, C_in, n, n) -> (N, C_out, 2n + k - 2, ...)``."""
    if layer.stride != (2, 2) or layer.padding != (0, 0) or layer.kernel_size[0] % 2:
        raise ValueError(f"sub-pixel form needs stride 2, no padding, an even kernel: {layer}")
    w, b = subpixel_weight(layer)
    q = w.shape[-1]
    y = F.pixel_shuffle(F.conv2d(x, w, b, padding=q - 1), 2)
    size = 2 * (x.shape[-1] - 1) + layer.kernel_size[0]
    return y[..., :size, :size]


def vae_loss(
    recon: torch.Tensor, x: torch.Tensor, mu: torch.Tensor, log_sigma: torch.Tensor,
    kl_tolerance: float = 0.0,
) -> dict[str, torch.Tensor]:
    """Negative ELBO, per image, averaged over the batch, with World Models' KL tolerance.

    ``recon = mean_n sum_pixels (recon - x)^2`` (summed squared error per image);
    ``kl_n = -1/2 sum_l (1 + 2 log_sigma - mu^2 - sigma^2)`` = KL(N(mu, sigma) || N(0, I));
    ``loss = mean_n [recon_n + max(kl_n, kl_tolerance * L)]``. ``kl_tolerance = 0`` is the
    plain ELBO. Ha & Schmidhuber's own VAE used 0.5 ("free bits"): the first 0.5 nats per
    latent dimension are not penalised, which keeps the encoder from collapsing onto the
    mean image while the decoder is still learning. Returns ``{"loss", "recon", "kl"}``
    (scalars; ``kl`` is the unclamped KL).
    """
    recon_err = (recon - x).pow(2).flatten(1).sum(1)
    kl = -0.5 * (1.0 + 2.0 * log_sigma - mu.pow(2) - (2.0 * log_sigma).exp()).sum(1)
    kl_term = kl.clamp(min=kl_tolerance * mu.shape[1]) if kl_tolerance > 0 else kl
    return {"loss": (recon_err + kl_term).mean(), "recon": recon_err.mean(), "kl": kl.mean()}


def to_float_images(images: Any, channels: int = 3, size: int = 64) -> torch.Tensor:
    """uint8 in [0, 255] or float in [0, 1], ``(N, C, size, size)`` -> float32 tensor in [0, 1].

    Raises ``ValueError`` for another shape, dtype or a float outside [0, 1].
    """
    t = torch.as_tensor(images)
    expected = (channels, size, size)
    if t.ndim != 4 or tuple(t.shape[1:]) != expected:
        raise ValueError(f"expected images of shape (N, {channels}, {size}, {size}), "
                         f"got {tuple(t.shape)}")
    if t.dtype == torch.uint8:
        return t.to(torch.float32).div_(255.0)
    if not t.is_floating_point():
        raise ValueError(f"images must be uint8 or float in [0, 1], got dtype {t.dtype}")
    t = t.to(torch.float32)
    if t.numel() and (float(t.min()) < 0.0 or float(t.max()) > 1.0):
        raise ValueError(
            f"float images must lie in [0, 1], got range [{float(t.min()):.3g}, "
            f"{float(t.max()):.3g}] (pass uint8 for 0..255 data)"
        )
    return t


def encode_mean(model: VAE, images: Any, batch_size: int = 256) -> np.ndarray:
    """Latent means ``mu`` of ``images (..., C, 64, 64)`` (uint8 or float) -> float32 ``(..., L)``.

    Batched, without gradients, in eval mode (the model's mode is restored afterwards).
    Leading dimensions are kept, so rollouts ``(R, T, C, 64, 64)`` give ``(R, T, L)``.
    """
    arr = images if isinstance(images, np.ndarray) else torch.as_tensor(images).numpy()
    lead = arr.shape[:-3]
    flat = arr.reshape((-1, *arr.shape[-3:]))
    was_training = model.training
    model.eval()
    out = []
    try:
        with torch.no_grad():
            for i in range(0, flat.shape[0], batch_size):
                chunk = flat[i:i + batch_size]
                x = to_float_images(chunk, model.config["channels"], model.image_size)
                out.append(model.encode(x)[0])
    finally:
        model.train(was_training)
    mu = torch.cat(out) if out else torch.zeros(0, model.latent_dim)
    return mu.numpy().astype(np.float32).reshape((*lead, model.latent_dim))
