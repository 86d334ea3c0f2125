"""Controller fitness inside the world model ("learning inside a dream", Ha & Schmidhuber).

``DreamEvaluator.evaluate(params (P, 867), generation) -> totals (P, E)``: each candidate
runs ``R`` = ``budget.dream_rollouts`` episodes per corner entirely inside the MDN-RNN. An
episode starts from the VAE mean of that corner's real first frame ``z_0`` and zero LSTM
state; every step::

    a_t = max_step * tanh(W [z_t, h_{t-1}] + b)          the controller, as in the scene
    h_t, MDN(h_t) = MDRNNCell(z_t, a_t, h_{t-1})
    r_t = predicted reward (the head's reward output), summed over the episode
    z_{t+1} ~ sum_k pi_k(tau) N(mu_k, tau sigma_k^2)     pi_k(tau) = softmax(logit_k / tau)

(``tau = 0``: the likeliest component's mean, no noise). All ``P x R x E`` episodes advance
in one batched cell call per step (under bf16 autocast where the budget's precision is
bf16: about 2x the steps per second on this CPU's AMX units).

RNG ownership: the noise of generation ``g`` is drawn from a generator seeded by
``SeedSequence(seed, spawn_key=(g,))`` and shared by every candidate of that generation
(common random numbers: candidates are ranked on the same dream, so the ranking reflects
the parameters, not the draw). The evaluator keeps no state between calls, so a resumed
CMA-ES run dreams exactly what an uninterrupted one would.

``DreamFitness`` is the CMA-ES fitness in ``controller_training = "dream"``: it dreams, and
every ``dream_check_every`` generations (and at the first) also runs that population in
the real scene, records the Spearman correlation of predicted and real totals in the CMA
state, and hands the real totals to CMA-ES; a correlation below ``dream_min_spearman``
switches the remaining generations to the real scene. What was checked and whether it
switched lands in the run's result (``RunResult.controller``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from scipy import stats

from vpopt.objective.budget import Budget
from vpopt.worldmodel.compute import autocast
from vpopt.worldmodel.controller import population_actions
from vpopt.worldmodel.mdrnn import MDRNN


class DreamEvaluator:
    """Predicted episode totals of a population; see the module doc."""

    def __init__(self, mdrnn: MDRNN, first_latents: torch.Tensor, max_step: float,
                 frames: int, temperature: float, rollouts: int, seed: int,
                 precision: str = "fp32") -> None:
        if first_latents.ndim != 2:
            raise ValueError(f"first_latents must be (E, L), got {tuple(first_latents.shape)}")
        self.cell = mdrnn.eval().cell()
        self.z0 = first_latents.to(torch.float32)
        self.max_step, self.frames = float(max_step), int(frames)
        self.temperature, self.rollouts, self.seed = float(temperature), int(rollouts), seed
        self.precision = precision  # "bf16": the cell under autocast, state kept in fp32
        self.steps_run, self.seconds = 0, 0.0

    def _noise(self, generation: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Shared ``(u (T, R*E), eps (T, R*E, L))`` for one generation."""
        ss = np.random.SeedSequence(self.seed, spawn_key=(int(generation),))
        gen = torch.Generator().manual_seed(int(ss.generate_state(1, np.uint64)[0] >> 1))
        n = self.rollouts * self.z0.shape[0]
        u = torch.rand(self.frames, n, generator=gen)
        eps = torch.randn(self.frames, n, self.z0.shape[1], generator=gen)
        return u, eps

    def _next_latent(self, out: Any, u: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        """Sample ``z_{t+1}`` for ``(N,)`` episodes from the mixture (``u``, ``eps`` per N)."""
        tau = self.temperature
        if tau == 0.0:
            k = out.log_pi.argmax(-1)
        else:
            cdf = torch.softmax(out.log_pi / tau, dim=-1).cumsum(-1)
            k = (cdf < u[:, None]).sum(-1).clamp_max(cdf.shape[-1] - 1)
        idx = k[:, None, None].expand(-1, 1, out.mus.shape[-1])
        mu = out.mus.gather(1, idx)[:, 0]
        if tau == 0.0:
            return mu
        sigma = out.log_sigmas.gather(1, idx)[:, 0].exp()
        return mu + sigma * (tau ** 0.5) * eps

    @torch.no_grad()
    def evaluate(self, params: np.ndarray, generation: int) -> np.ndarray:
        """Predicted totals ``(P, E)`` (mean over the ``R`` dreams per corner)."""
        start = time.perf_counter()
        theta = torch.as_tensor(np.atleast_2d(params), dtype=torch.float32)
        p, e, r = theta.shape[0], self.z0.shape[0], self.rollouts
        u, eps = self._noise(generation)
        # one tiling per generation, not per step: candidate-major, like the episodes
        u, eps = u.repeat(1, p), eps.repeat(1, p, 1)
        per = r * e  # episodes per candidate, ordered (rollout, corner)
        z = self.z0.repeat(r, 1).repeat(p, 1)  # (P*R*E, L)
        h, c = self.cell.initial_state(p * per)
        totals = torch.zeros(p * per)
        for t in range(self.frames):
            x = torch.cat([z, h], dim=1).view(p, per, -1)
            a = population_actions(theta, x, self.max_step).reshape(p * per, -1)
            with autocast(torch.device("cpu"), self.precision):
                out, (h, c) = self.cell(z, a, (h, c))
            out = type(out)(*(x.float() for x in out))
            h, c = h.float(), c.float()
            totals += out.reward
            z = self._next_latent(out, u[t], eps[t])
        self.steps_run += p * per * self.frames
        self.seconds += time.perf_counter() - start
        return totals.view(p, r, e).mean(1).numpy().astype(np.float64)


class DreamFitness:
    """CMA-ES fitness ``(candidates, state) -> totals (P, E)`` for dream training."""

    def __init__(self, dream: DreamEvaluator, real: Callable[[np.ndarray], np.ndarray],
                 budget: Budget) -> None:
        self.dream, self.real, self.budget = dream, real, budget

    def __call__(self, candidates: np.ndarray, state: Any) -> np.ndarray:
        info = state.extra.setdefault("dream", {"checks": [], "switched_at": None})
        if info["switched_at"] is not None:
            return self.real(candidates)
        g = state.generation
        predicted = self.dream.evaluate(candidates, g)
        if g % self.budget.dream_check_every and g != self.budget.generations - 1:
            return predicted
        real = self.real(candidates)
        rho = spearman(predicted.mean(axis=1), real.mean(axis=1))
        info["checks"].append([g, rho])
        if not rho >= self.budget.dream_min_spearman:  # NaN (a flat ranking) switches too
            info["switched_at"] = g
        return real


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman rank correlation; NaN when either side has no spread."""
    if np.ptp(a) == 0 or np.ptp(b) == 0:
        return float("nan")
    return float(stats.spearmanr(a, b).statistic)
