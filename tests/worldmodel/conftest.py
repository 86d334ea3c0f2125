"""Small but real data for the world-model tests: a blob 'tip' moving over a 64x64 frame.

Each rollout has a red target square in one of four corners (its class) and a green
disk (the tip) driven by random 3-d actions: x, y move it, z changes its radius (depth).
Rewards are ``-||tip - target||`` as in the reaching task.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from vpopt.objective.budget import Budget

#: corner class -> target (x, y) in the unit square
TARGETS = np.array([[0.1, 0.1], [0.9, 0.1], [0.1, 0.9], [0.9, 0.9]])


def _render(tips: np.ndarray, corners: np.ndarray, background: np.ndarray,
            size: int = 64) -> np.ndarray:
    """tips (R, T, 3) in [0, 1], corners (R,), background (R, 3) uint8 -> frames uint8
    (R, T, 3, size, size)."""
    n_roll, n_steps = tips.shape[:2]
    yy, xx = np.mgrid[0:size, 0:size]
    frames = np.empty((n_roll, n_steps, 3, size, size), dtype=np.uint8)
    frames[:] = background[:, None, :, None, None]
    tx = (2 + TARGETS[corners] * (size - 16)).astype(int)  # (R, 2) top-left of the square
    for r in range(n_roll):
        frames[r, :, 0, tx[r, 1]:tx[r, 1] + 12, tx[r, 0]:tx[r, 0] + 12] = 230
    cx = 8 + tips[..., 0] * (size - 16)
    cy = 8 + tips[..., 1] * (size - 16)
    rad = 5 + 6 * tips[..., 2]
    disk = ((xx - cx[..., None, None]) ** 2 + (yy - cy[..., None, None]) ** 2
            <= rad[..., None, None] ** 2)
    frames[:, :, 1][disk] = 220
    frames[:, :, 2][disk] = 120
    return frames


def make_blob_rollouts(n_rollouts: int, n_steps: int = 50, seed: int = 0,
                       max_step: float = 0.05) -> dict[str, np.ndarray]:
    """The lead's .npz layout: frames, actions, rewards, tips, targets, corners."""
    rng = np.random.default_rng(seed)
    corners = np.arange(n_rollouts) % 4
    rng.shuffle(corners)
    actions = rng.uniform(-max_step, max_step, (n_rollouts, n_steps, 3)).astype(np.float32)
    tips = np.empty((n_rollouts, n_steps, 3))
    tips[:, 0] = rng.uniform(0.2, 0.8, (n_rollouts, 3))
    for t in range(1, n_steps):
        tips[:, t] = np.clip(tips[:, t - 1] + 3 * actions[:, t - 1], 0.0, 1.0)
    targets = np.concatenate([TARGETS[corners], np.full((n_rollouts, 1), 0.5)], axis=1)
    nxt = np.clip(tips + 3 * actions, 0.0, 1.0)
    rewards = -np.linalg.norm(nxt - targets[:, None], axis=-1)
    background = rng.integers(0, 120, (n_rollouts, 3)).astype(np.uint8)
    return {"frames": _render(tips, corners, background), "actions": actions,
            "rewards": rewards.astype(np.float32), "tips": tips.astype(np.float32),
            "targets": targets.astype(np.float32), "corners": corners.astype(np.int64)}


def tiny_budget(**changes) -> Budget:
    base = Budget(name="test", rollouts=8, vae_epochs=2, vae_batch=32, mdrnn_epochs=2,
                  mdrnn_batch=16, seq_len=16, lr_patience=2, stop_patience=4,
                  generations=10, popsize=4)
    return dataclasses.replace(base, **changes)


@pytest.fixture(name="tiny_budget", scope="session")
def _tiny_budget_fixture():
    """``tiny_budget(**changes) -> Budget`` (a fixture: test modules never import conftest)."""
    return tiny_budget


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """One torch thread, as in the pipeline's worker processes (and for determinism)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def blobs() -> dict[str, dict[str, np.ndarray]]:
    """Train/held-out split by rollout."""
    train = make_blob_rollouts(16, n_steps=20, seed=1)
    held = make_blob_rollouts(8, n_steps=10, seed=2)
    return {"train": train, "heldout": held}
