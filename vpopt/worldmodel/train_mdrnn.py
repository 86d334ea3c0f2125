"""MDN-RNN training on encoded rollouts with the paper's schedule.

Data: per rollout ``r`` and step ``t`` (``T`` = 50), the latent ``z_t`` of observation
``o_t`` (the frame before action ``a_t``), ``a_t`` and reward ``r_t``. Training windows
are every ``seq_len``-step slice (stride 1 by default, as ctallec/world-models) of every
rollout: inputs ``(z_t, a_t)``, targets ``(z_{t+1}, r_t, done_t)`` with ``done_t = 1`` on a
rollout's last step only. That last step has no ``z_{t+1}`` (no frame is recorded after
the last action), so its GMM term is masked out; its reward and terminal terms are kept.

Latents: pass the VAE MEANS ``mu``. The controller is fed ``mu`` and the cell's ``h`` at
rollout time, so training the LSTM on means makes its training inputs the inputs it
later sees; means are also deterministic and encoded once. (Ha & Schmidhuber sample
``z ~ q(z|x)`` as augmentation; ``train_mdrnn`` accepts sampled latents just the same.)

Randomness: weight init and the window shuffle, both from ``seed``; bit-identical
weights for the same data and seed with ``torch.set_num_threads(1)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from vpopt.worldmodel.fitting import (
    MeanMeter,
    Progress,
    Schedule,
    TrainingBudget,
    fit,
    generator,
    seeded_init,
)
from vpopt.worldmodel.mdrnn import MDRNN, mdrnn_loss


def terminal_flags(n_rollouts: int, n_steps: int) -> np.ndarray:
    """``(R, T)`` float32: 1 on the last step of each rollout, 0 otherwise."""
    done = np.zeros((n_rollouts, n_steps), dtype=np.float32)
    done[:, -1] = 1.0
    return done


def _as_array(name: str, x: Any, ndim: int) -> np.ndarray:
    arr = x.numpy() if isinstance(x, torch.Tensor) else np.asarray(x)
    if arr.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimensions, got shape {arr.shape}")
    return np.ascontiguousarray(arr, dtype=np.float32)


class SequenceSet:
    """The ``seq_len``-step windows of a set of rollouts, batched time-major ``(S, B, D)``.

    Windows start every ``stride`` steps (1: all ``T - seq_len + 1`` of them) and always at
    ``T - seq_len``, so every rollout's last (terminal) step is in some window.
    """

    def __init__(self, latents: Any, actions: Any, rewards: Any, seq_len: int,
                 stride: int = 1) -> None:
        z = _as_array("latents", latents, 3)
        a = _as_array("actions", actions, 3)
        r = _as_array("rewards", rewards, 2)
        n_roll, n_steps = z.shape[:2]
        if a.shape[:2] != (n_roll, n_steps) or r.shape != (n_roll, n_steps):
            raise ValueError(f"latents {z.shape}, actions {a.shape} and rewards {r.shape} "
                             "must share (R, T)")
        if n_roll == 0 or n_steps < seq_len:
            raise ValueError(f"need >= 1 rollout of >= seq_len={seq_len} steps, got {z.shape}")
        self.seq_len, self.latent_dim, self.action_dim = seq_len, z.shape[2], a.shape[2]
        self.z, self.a, self.r = torch.from_numpy(z), torch.from_numpy(a), torch.from_numpy(r)
        self.z_next = torch.cat([self.z[:, 1:], torch.zeros_like(self.z[:, :1])], dim=1)
        self.mask = torch.ones(n_roll, n_steps)
        self.mask[:, -1] = 0.0
        self.done = torch.from_numpy(terminal_flags(n_roll, n_steps))
        if stride < 1:
            raise ValueError(f"window stride must be >= 1, got {stride}")
        # every stride-th start, plus the last one so each rollout's terminal step is seen
        starts = torch.unique(torch.cat([torch.arange(0, n_steps - seq_len + 1, stride),
                                         torch.tensor([n_steps - seq_len])]))
        rolls = torch.arange(n_roll)
        self.windows = torch.cartesian_prod(rolls, starts)  # (N, 2): rollout, start

    def __len__(self) -> int:
        return int(self.windows.shape[0])

    def batch(self, idx: torch.Tensor) -> dict[str, torch.Tensor]:
        """Windows ``idx`` -> ``latents, actions, next_latents (S, B, .)``, ``rewards, dones,
        mask (S, B)``."""
        roll, start = self.windows[idx, 0:1], self.windows[idx, 1:2]
        t = start + torch.arange(self.seq_len)  # (B, S)
        roll = roll.expand_as(t)

        def take(x: torch.Tensor) -> torch.Tensor:
            return x[roll, t].transpose(0, 1).contiguous()

        return {"latents": take(self.z), "actions": take(self.a), "next_latents": take(self.z_next),
                "rewards": take(self.r), "dones": take(self.done), "mask": take(self.mask)}


def _mdrnn_epoch(model: MDRNN, data: SequenceSet, batch: int, gen: torch.Generator | None,
                 optimizer: torch.optim.Optimizer | None,
                 reward_weight: float = 1.0) -> dict[str, float]:
    """One pass over ``data``'s windows: shuffled and trained if ``optimizer``, else evaluated."""
    n = len(data)
    order = torch.randperm(n, generator=gen) if optimizer is not None else torch.arange(n)
    meter = MeanMeter()
    for i in range(0, n, batch):
        b = data.batch(order[i:i + batch])
        out, _, _ = model(b["latents"], b["actions"])
        parts = mdrnn_loss(out, b["next_latents"], b["rewards"], b["dones"], b["mask"],
                           reward_weight)
        if optimizer is not None:
            optimizer.zero_grad(set_to_none=True)
            parts["loss"].backward()
            optimizer.step()
        meter.add(parts, b["latents"].shape[1])
    return meter.means()


def train_mdrnn(
    latents_train: Any, actions_train: Any, rewards_train: Any,
    latents_heldout: Any, actions_heldout: Any, rewards_heldout: Any,
    budget: TrainingBudget, seed: int, progress: Progress | None = None, *,
    hidden: int = 256, n_gaussians: int = 5, eval_batch: int = 256, window_stride: int = 1,
) -> tuple[MDRNN, dict[str, Any]]:
    """Train an ``MDRNN`` on ``(R, T, L)`` latents, ``(R, T, A)`` actions, ``(R, T)`` rewards.

    Uses ``budget.mdrnn_lr``, ``mdrnn_batch`` (windows per step), ``mdrnn_epochs``,
    ``mdrnn_reward_weight`` (the reward term's weight in the loss),
    ``seq_len``, ``lr_patience`` and ``stop_patience``; early-stopped on the held-out
    rollouts' windows. Returns the best-held-out model (eval mode) and the history of
    ``fitting.fit`` (metrics ``loss``, ``gmm``, ``mse``, ``bce``) plus ``n_train_windows``,
    ``n_heldout_windows``. ``window_stride`` > 1 thins the overlapping training windows
    (epoch cost ~ 1 / stride; the held-out set keeps every window).
    """
    train = SequenceSet(latents_train, actions_train, rewards_train, budget.seq_len,
                        window_stride)
    held = SequenceSet(latents_heldout, actions_heldout, rewards_heldout, budget.seq_len)
    if (held.latent_dim, held.action_dim) != (train.latent_dim, train.action_dim):
        raise ValueError("held-out latents/actions differ in width from the training ones")
    schedule = Schedule(budget.mdrnn_lr, budget.mdrnn_epochs, budget.mdrnn_batch,
                        budget.lr_patience, budget.stop_patience)
    with seeded_init(seed):
        model = MDRNN(train.latent_dim, train.action_dim, hidden, n_gaussians)
    gen = generator(seed, 3)
    w_r = budget.mdrnn_reward_weight
    history = fit(
        "MDN-RNN", model, lambda opt: _mdrnn_epoch(model, train, schedule.batch, gen, opt, w_r),
        lambda: _mdrnn_epoch(model, held, eval_batch, None, None, w_r), schedule, progress)
    history.update(n_train_windows=len(train), n_heldout_windows=len(held))
    return model, history
