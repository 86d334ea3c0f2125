"""MDN-RNN world model on the VAE's latent space (paper Fig. 3; after ctallec/world-models).

One LSTM reads ``x_t = concat(z_t, a_t)`` (``latent_dim + action_dim`` = 32 + 3 = 35) into a
``hidden`` = 256 state ``h_t``; a dense layer maps ``h_t`` to ``2 K L + K + 2`` = 327 numbers
(``K`` = 5 Gaussians, ``L`` = 32), laid out as::

    [ mus (K*L) | log_sigmas (K*L) | mixture logits (K) | reward (1) | terminal logit (1) ]

The mixture weights are shared across the latent dimensions (diagonal Gaussians), as in
Ha & Schmidhuber's and ctallec's models. ``log_sigma`` is clamped to
``[log_sigma_min, log_sigma_max]`` so the likelihood stays finite.

Shapes: sequences are time-major, ``(T, B, D)``; the single-step ``MDRNNCell`` (for
rollouts and the controller) takes ``(B, D)`` and shares the LSTM's parameters.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import torch
import torch.nn.functional as F
from torch import nn


class MDNOutput(NamedTuple):
    """Prediction for the next step; ``...`` is ``(T, B)`` for sequences, ``(B,)`` for a cell."""

    mus: torch.Tensor  # (..., K, L)
    log_sigmas: torch.Tensor  # (..., K, L), clamped
    log_pi: torch.Tensor  # (..., K), log mixture weights (log_softmax of the logits)
    reward: torch.Tensor  # (...)
    done_logit: torch.Tensor  # (...), terminal flag logit


class MDNHead(nn.Module):
    """``Linear(hidden -> 2 K L + K + 2)`` split into an ``MDNOutput``."""

    def __init__(self, hidden: int, latent_dim: int, n_gaussians: int,
                 log_sigma_min: float, log_sigma_max: float) -> None:
        super().__init__()
        if not log_sigma_min < log_sigma_max:
            raise ValueError(f"need log_sigma_min < log_sigma_max, got {log_sigma_min}, "
                             f"{log_sigma_max}")
        self.latent_dim, self.n_gaussians = latent_dim, n_gaussians
        self.log_sigma_min, self.log_sigma_max = log_sigma_min, log_sigma_max
        self.linear = nn.Linear(hidden, 2 * n_gaussians * latent_dim + n_gaussians + 2)

    def forward(self, h: torch.Tensor) -> MDNOutput:
        """``h (..., hidden)`` -> ``MDNOutput`` with leading shape ``...``."""
        out = self.linear(h)
        k, lat = self.n_gaussians, self.latent_dim
        stride = k * lat
        lead = out.shape[:-1]
        mus = out[..., :stride].reshape(*lead, k, lat)
        log_sigmas = out[..., stride:2 * stride].reshape(*lead, k, lat)
        log_sigmas = log_sigmas.clamp(self.log_sigma_min, self.log_sigma_max)
        log_pi = F.log_softmax(out[..., 2 * stride:2 * stride + k], dim=-1)
        return MDNOutput(mus, log_sigmas, log_pi, out[..., -2], out[..., -1])


class MDRNN(nn.Module):
    """LSTM + MDN head over whole sequences. ``config`` holds the constructor arguments."""

    def __init__(self, latent_dim: int = 32, action_dim: int = 3, hidden: int = 256,
                 n_gaussians: int = 5, log_sigma_min: float = -7.0,
                 log_sigma_max: float = 2.0) -> None:
        super().__init__()
        self.config: dict[str, Any] = {
            "latent_dim": latent_dim, "action_dim": action_dim, "hidden": hidden,
            "n_gaussians": n_gaussians, "log_sigma_min": log_sigma_min,
            "log_sigma_max": log_sigma_max,
        }
        self.latent_dim, self.action_dim, self.hidden = latent_dim, action_dim, hidden
        self.rnn = nn.LSTM(latent_dim + action_dim, hidden)
        self.head = MDNHead(hidden, latent_dim, n_gaussians, log_sigma_min, log_sigma_max)

    def forward(
        self, latents: torch.Tensor, actions: torch.Tensor,
        hidden: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> tuple[MDNOutput, torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        """``latents (T, B, L)``, ``actions (T, B, A)`` -> ``(MDNOutput (T, B, ...), hs, state)``.

        ``hs (T, B, H)`` are the LSTM outputs ``h_t``; ``state = (h_n, c_n)``, each
        ``(1, B, H)``. ``hidden`` is the initial ``(h_0, c_0)`` (zeros when ``None``).
        """
        hs, state = self.rnn(torch.cat([latents, actions], dim=-1), hidden)
        return self.head(hs), hs, state

    def cell(self) -> MDRNNCell:
        """A single-step view of this model sharing its parameters."""
        return MDRNNCell(self)


class MDRNNCell(nn.Module):
    """One step of an ``MDRNN``: an ``nn.LSTMCell`` whose parameters ARE the LSTM's layer 0.

    The parameter tensors are the same objects as the ``MDRNN``'s, so training or
    ``load_state_dict`` on the ``MDRNN`` is seen by the cell without copying. Stepping the
    cell T times equals running the ``MDRNN`` on the T-step sequence.
    """

    def __init__(self, mdrnn: MDRNN) -> None:
        super().__init__()
        rnn = mdrnn.rnn
        self.latent_dim, self.action_dim, self.hidden = (
            mdrnn.latent_dim, mdrnn.action_dim, mdrnn.hidden)
        self.lstm_cell = nn.LSTMCell(rnn.input_size, rnn.hidden_size)
        self.lstm_cell.weight_ih = rnn.weight_ih_l0
        self.lstm_cell.weight_hh = rnn.weight_hh_l0
        self.lstm_cell.bias_ih = rnn.bias_ih_l0
        self.lstm_cell.bias_hh = rnn.bias_hh_l0
        self.head = mdrnn.head

    def initial_state(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Zero ``(h, c)``, each ``(B, H)``, as at the start of an episode."""
        w = self.lstm_cell.weight_hh
        zeros = torch.zeros(batch, self.hidden, dtype=w.dtype, device=w.device)
        return zeros, zeros.clone()

    def step(
        self, latent: torch.Tensor, action: torch.Tensor,
        hidden: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``latent (B, L)``, ``action (B, A)``, ``(h, c)`` -> next ``(h, c)`` (no MDN head)."""
        return self.lstm_cell(torch.cat([latent, action], dim=-1), hidden)

    def forward(
        self, latent: torch.Tensor, action: torch.Tensor,
        hidden: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> tuple[MDNOutput, tuple[torch.Tensor, torch.Tensor]]:
        """``latent (B, L)``, ``action (B, A)`` -> ``(MDNOutput (B, ...), (h, c))``."""
        h, c = self.step(latent, action, hidden)
        return self.head(h), (h, c)


def gmm_nll(target: torch.Tensor, mus: torch.Tensor, log_sigmas: torch.Tensor,
            log_pi: torch.Tensor) -> torch.Tensor:
    """Negative log-likelihood of ``target (..., L)`` under the diagonal Gaussian mixture.

    ``-log sum_k pi_k prod_l N(x_l; mu_kl, sigma_kl)``, computed as
    ``-logsumexp_k [log pi_k + sum_l (-(x_l - mu_kl)^2 / (2 sigma_kl^2) - log sigma_kl
    - log(2 pi) / 2)]``. ``mus``, ``log_sigmas`` are ``(..., K, L)``, ``log_pi`` ``(..., K)``.
    Returns ``(...)``, one value per target vector.
    """
    x = target.unsqueeze(-2)
    z = (x - mus) * torch.exp(-log_sigmas)
    log_n = -0.5 * z.pow(2) - log_sigmas - 0.5 * math.log(2.0 * math.pi)
    return -torch.logsumexp(log_pi + log_n.sum(-1), dim=-1)


def mdrnn_loss(out: MDNOutput, next_latents: torch.Tensor, rewards: torch.Tensor,
               dones: torch.Tensor, mask: torch.Tensor | None = None,
               reward_weight: float = 1.0) -> dict[str, torch.Tensor]:
    """Training loss of the MDN-RNN; all inputs ``(T, B, ...)``.

    ``gmm = sum(mask * gmm_nll(z_{t+1})) / sum(mask)`` (``mask (T, B)`` is 0 where no next
    latent exists, i.e. at a rollout's last step), ``mse = mean (r_hat_t - r_t)^2``,
    ``bce = mean BCEWithLogits(d_hat_t, done_t)``; ``loss = gmm + w_r mse + bce`` with
    ``w_r = reward_weight`` (1 in World Models; larger makes the LSTM carry the reward).
    Returns ``{"loss", "gmm", "mse", "bce"}`` (scalars).
    """
    nll = gmm_nll(next_latents, out.mus, out.log_sigmas, out.log_pi)
    if mask is None:
        gmm = nll.mean()
    else:
        m = mask.to(nll.dtype)
        gmm = (nll * m).sum() / m.sum().clamp_min(1.0)
    mse = F.mse_loss(out.reward, rewards)
    bce = F.binary_cross_entropy_with_logits(out.done_logit, dones.to(out.done_logit.dtype))
    return {"loss": gmm + reward_weight * mse + bce, "gmm": gmm, "mse": mse, "bce": bce}
