"""Linear controller of the World Models agent (paper Fig. 4), trained by CMA-ES.

Input ``x = concat(mu_t, h_t)``: the VAE's latent mean (32) and the MDN-RNN's LSTM hidden
state (256), 288 numbers. One dense layer, no hidden layer, then a bounded squash::

    action = max_step * tanh(W x + b)          W (3, 288), b (3,): 864 + 3 = 867 parameters

so each component of the end-effector displacement lies in ``(-max_step, max_step)``
metres per frame. The flat parameter vector CMA-ES searches over is ``[W.ravel(), b]``
(``W`` row-major), the order of ``torch.nn.utils.parameters_to_vector``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn


class Controller(nn.Module):
    """``action = max_step * tanh(Linear(in_dim -> action_dim)(x))``; ``x (..., in_dim)``."""

    def __init__(self, max_step: float, latent_dim: int = 32, hidden: int = 256,
                 action_dim: int = 3) -> None:
        super().__init__()
        if not max_step > 0:
            raise ValueError(f"max_step must be > 0, got {max_step!r}")
        self.config: dict[str, Any] = {"max_step": float(max_step), "latent_dim": latent_dim,
                                       "hidden": hidden, "action_dim": action_dim}
        self.max_step = float(max_step)
        self.in_dim, self.action_dim = latent_dim + hidden, action_dim
        self.linear = nn.Linear(self.in_dim, action_dim)

    @property
    def n_params(self) -> int:
        """Length of the flat parameter vector: ``(in_dim + 1) * action_dim`` (867)."""
        return (self.in_dim + 1) * self.action_dim

    def forward(self, latent: torch.Tensor, hidden: torch.Tensor) -> torch.Tensor:
        """``latent (..., L)``, ``hidden (..., H)`` -> ``action (..., A)``."""
        x = torch.cat([latent, hidden], dim=-1)
        return self.max_step * torch.tanh(self.linear(x))

    def get_flat(self) -> np.ndarray:
        """The parameters as a float64 ``(n_params,)`` array ``[W.ravel(), b]`` (for CMA-ES)."""
        vec = nn.utils.parameters_to_vector(self.parameters())
        return vec.detach().cpu().numpy().astype(np.float64)

    def set_flat(self, flat: Any) -> None:
        """Load a ``(n_params,)`` vector (numpy or tensor, any float dtype) into W and b."""
        vec = torch.as_tensor(flat, dtype=self.linear.weight.dtype).reshape(-1)
        if vec.numel() != self.n_params:
            raise ValueError(f"expected {self.n_params} controller parameters, got {vec.numel()}")
        n_w = self.linear.weight.numel()
        with torch.no_grad():  # copy_, so the caller's array is never aliased
            self.linear.weight.copy_(vec[:n_w].view_as(self.linear.weight))
            self.linear.bias.copy_(vec[n_w:])


def population_actions(params: Any, inputs: torch.Tensor, max_step: float) -> torch.Tensor:
    """Actions of a whole CMA-ES population in one call.

    ``params (P, (D + 1) * A)`` holds one flat ``[W.ravel(), b]`` vector per candidate (as
    ``Controller.get_flat``), ``inputs (P, E, D)`` the ``concat(mu, h)`` of ``E``
    environments per candidate. Returns ``max_step * tanh(x W_p^T + b_p)``, ``(P, E, A)``,
    equal to each candidate's ``Controller`` applied to its own inputs.
    """
    if inputs.ndim != 3:
        raise ValueError(f"inputs must be (P, E, D), got shape {tuple(inputs.shape)}")
    p, _, d = inputs.shape
    theta = torch.as_tensor(params, dtype=inputs.dtype, device=inputs.device)
    if theta.ndim != 2 or theta.shape[0] != p or theta.shape[1] % (d + 1):
        raise ValueError(f"params must be (P={p}, (D + 1) * A) with D={d}, got "
                         f"{tuple(theta.shape)}")
    a = theta.shape[1] // (d + 1)
    weight = theta[:, :a * d].reshape(p, a, d)
    bias = theta[:, a * d:].reshape(p, 1, a)
    return max_step * torch.tanh(torch.baddbmm(bias, inputs, weight.transpose(1, 2)))
