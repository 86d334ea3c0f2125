"""The paper's training schedule, shared by the VAE and the MDN-RNN.

Adam at a start learning rate; the held-out loss is evaluated after every epoch. Paper:
"if the loss did not improve for five consecutive epochs, the learning rate was halved
... if the loss did not improve for more than 30 epochs ... we stopped training". Here:

- the learning rate is halved at the end of the ``lr_patience``-th epoch in a row without
  a new best (and again after each further ``lr_patience``), by
  ``ReduceLROnPlateau(factor=0.5, patience=lr_patience - 1, threshold=0)``: torch's
  ``patience`` counts the bad epochs it tolerates, so it is one less than ours;
- training stops at the end of the ``stop_patience``-th epoch in a row without a new best,
  or after ``max_epochs``;
- the weights of the best held-out epoch are restored at the end.

"Improved" means strictly below the best held-out loss so far, for all three rules.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch
from torch import nn


class TrainingBudget(Protocol):
    """The training fields ``train_vae`` and ``train_mdrnn`` read (``vpopt.objective.Budget``
    has them all; the world model's layer does not import the objective's, which sits
    above it)."""

    vae_lr: float
    vae_epochs: int
    vae_batch: int
    vae_kl_tolerance: float
    vae_ramp_epoch: int
    vae_ramp_batch: int
    vae_ramp_lr: float
    mdrnn_lr: float
    mdrnn_epochs: int
    mdrnn_batch: int
    mdrnn_reward_weight: float
    seq_len: int
    lr_patience: int
    stop_patience: int


#: progress(epoch (1-based), max_epochs, metrics of that epoch)
Progress = Callable[[int, int, dict[str, Any]], None]


@dataclass(frozen=True)
class Schedule:
    """The fields of a ``Budget`` one training run uses."""

    lr: float
    max_epochs: int
    batch: int
    lr_patience: int
    stop_patience: int
    #: torch's fused Adam (one kernel for the whole update): a third of a batch-16 VAE
    #: step went to the multi-tensor update here; it rounds differently, so only the
    #: fast kernels use it
    fused_adam: bool = False

    def __post_init__(self) -> None:
        for key in ("max_epochs", "batch", "lr_patience", "stop_patience"):
            value = getattr(self, key)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{key} must be a positive integer, got {value!r}")
        if not self.lr > 0:
            raise ValueError(f"learning rate must be > 0, got {self.lr!r}")


def derive_seed(seed: int, stream: int) -> int:
    """An independent 63-bit seed for random stream ``stream`` of run ``seed``."""
    state = np.random.SeedSequence([int(seed), int(stream)]).generate_state(2, np.uint32)
    return int((int(state[0]) << 31) ^ int(state[1]))


def generator(seed: int, stream: int) -> torch.Generator:
    """A CPU ``torch.Generator`` seeded with ``derive_seed(seed, stream)``."""
    return torch.Generator().manual_seed(derive_seed(seed, stream))


@contextmanager
def seeded_init(seed: int) -> Iterator[None]:
    """Seed torch's global RNG for weight initialisation without disturbing the caller's."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(derive_seed(seed, 0))
        yield


def _check_finite(name: str, metrics: dict[str, float], epoch: int, lr: float) -> None:
    if not all(math.isfinite(v) for v in metrics.values()):
        raise FloatingPointError(
            f"{name} training diverged at epoch {epoch} (lr={lr:g}): {metrics}")


def fit(
    name: str, model: nn.Module, train_epoch: Callable[[torch.optim.Optimizer], dict[str, float]],
    evaluate: Callable[[], dict[str, float]], schedule: Schedule,
    progress: Progress | None = None,
    before_epoch: Callable[[int, torch.optim.Optimizer], None] | None = None,
) -> dict[str, Any]:
    """Run the schedule. ``train_epoch(optimizer)`` makes one pass and returns mean train
    metrics (key ``"loss"`` required); ``evaluate()`` returns held-out metrics (same keys).
    ``before_epoch(epoch, optimizer)``, if given, runs first in each epoch (1-based), before
    the epoch's learning rate is recorded (a schedule of the caller's, e.g. a batch ramp).

    Returns the history ``{"epochs": [per-epoch dict], "best_epoch", "best_heldout_loss",
    "stop_reason", "seconds"}``; each epoch dict holds ``epoch``, ``lr`` (used that epoch),
    ``train_<key>``, ``heldout_<key>``, ``improved`` and ``seconds``. The model is left
    with the best epoch's weights.
    """
    optimizer = (torch.optim.Adam(model.parameters(), lr=schedule.lr, fused=True)
                 if schedule.fused_adam else torch.optim.Adam(model.parameters(), lr=schedule.lr))
    scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(
        optimizer, mode="min", factor=0.5, patience=schedule.lr_patience - 1, threshold=0.0)
    best, best_epoch, best_state, bad = math.inf, 0, None, 0
    epochs: list[dict[str, Any]] = []
    stop_reason, start = "max_epochs", time.perf_counter()
    for epoch in range(1, schedule.max_epochs + 1):
        if before_epoch is not None:
            before_epoch(epoch, optimizer)
        t0, lr = time.perf_counter(), float(optimizer.param_groups[0]["lr"])
        model.train()
        train = train_epoch(optimizer)
        model.eval()
        with torch.no_grad():
            held = evaluate()
        _check_finite(name, {**train, **{f"heldout_{k}": v for k, v in held.items()}}, epoch, lr)
        improved = held["loss"] < best
        if improved:
            best, best_epoch, bad = held["loss"], epoch, 0
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        else:
            bad += 1
        scheduler.step(held["loss"])
        record: dict[str, Any] = {"epoch": epoch, "lr": lr}
        record.update({f"train_{k}": float(v) for k, v in train.items()})
        record.update({f"heldout_{k}": float(v) for k, v in held.items()})
        record.update(improved=improved, seconds=time.perf_counter() - t0)
        epochs.append(record)
        if progress is not None:
            progress(epoch, schedule.max_epochs, record)
        if bad >= schedule.stop_patience:
            stop_reason = "early_stop"
            break
    if best_state is not None:
        model.load_state_dict(best_state)
    model.eval()
    return {"epochs": epochs, "best_epoch": best_epoch, "best_heldout_loss": best,
            "stop_reason": stop_reason, "seconds": time.perf_counter() - start}


class MeanMeter:
    """Batch-size-weighted running means of a dict of scalar tensors."""

    def __init__(self) -> None:
        self.sums: dict[str, float] = {}
        self.count = 0

    def add(self, metrics: dict[str, torch.Tensor], n: int) -> None:
        for k, v in metrics.items():
            self.sums[k] = self.sums.get(k, 0.0) + float(v.detach()) * n
        self.count += n

    def means(self) -> dict[str, float]:
        return {k: s / max(self.count, 1) for k, s in self.sums.items()}
