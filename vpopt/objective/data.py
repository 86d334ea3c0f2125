"""Random-exploration rollouts for training the VAE and the MDN-RNN.

The policy is a Brownian walk in action space: ``a_{t+1} = clip(a_t + N(0, s^2), +-max_step)``
with ``s = max_step / 3``. Uniform noise per frame averages out and barely moves the arm; a
walk keeps it sweeping the workspace, so the VAE sees the tip everywhere, including over each
target. Targets are assigned round-robin then shuffled, so each is used equally often; in
a scene with target regions each region rollout then draws its target's point of the region
(``vpopt.scene.regions.rollout_targets``, from the same stream, after the shuffle).

One env steps the arm (IK and rewards only); each rollout's frames are then drawn in one
``render_batch`` call of the env's renderer, the path the controller's evaluator uses.

Layout (what ``collect`` returns and the ``.npz`` holds): ``frames`` uint8 ``(R, T, 3, H, W)``
(observation before each action), ``actions`` float32 ``(R, T, 3)``, ``rewards`` float32
``(R, T)`` (after each action), ``tips`` float32 ``(R, T, 3)`` (tip when each frame was
rendered), ``targets`` float32 ``(R, 3)``, ``corners`` int64 ``(R,)``: each rollout's target
index (``0..SceneConfig.n_targets - 1``; the key keeps its first name, ``corners``): a
region's rollouts share their region's index and differ in ``targets``; a region scene's
data also hold ``drawn`` bool ``(R,)``, which rollouts drew their point of a region.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from vpopt.scene.config import SceneConfig
from vpopt.scene.env import ReachEnv
from vpopt.scene.regions import rollout_targets
from vpopt.scene.task import named_targets
from vpopt.scene.viewpoint import Viewpoint


def deal_targets(scene: SceneConfig, rollouts: int, rng: np.random.Generator
                 ) -> tuple[np.ndarray, np.ndarray | None]:
    """Each rollout's place (round-robin, shuffled) and, in a region scene, its centre
    ``(R, 3)`` (``None`` in a scene of named targets: the index says where)."""
    places = rng.permutation(np.arange(rollouts) % scene.n_targets)
    if not scene.has_regions:
        return places, None
    named = np.array([t.position for t in named_targets(scene)], float).reshape(-1, 3)
    return places, rollout_targets(places, named, scene.target_regions, rng)


def episode_start(env: ReachEnv, places: np.ndarray, centres: np.ndarray | None,
                  r: int) -> None:
    """Start rollout ``r`` of a deal (``deal_targets``)."""
    env.start_episode(int(places[r]) if centres is None else centres[r])


def brownian_actions(rng: np.random.Generator, frames: int, max_step: float) -> np.ndarray:
    """One rollout's actions, shape ``(frames, 3)``, within ``[-max_step, max_step]``."""
    a = np.empty((frames, 3))
    a[0] = rng.uniform(-max_step, max_step, 3)
    noise = rng.normal(0.0, max_step / 3.0, (frames, 3))
    for t in range(1, frames):
        a[t] = np.clip(a[t - 1] + noise[t], -max_step, max_step)
    return a.astype(np.float32)


def collect(viewpoint: Viewpoint, scene: SceneConfig, rollouts: int, rng: np.random.Generator,
            progress: Callable[[int], None] | None = None) -> dict[str, np.ndarray]:
    """Render ``rollouts`` random episodes from ``viewpoint``; see the module doc for layout."""
    targets, centres = deal_targets(scene, rollouts, rng)
    T, S = scene.episode_frames, scene.image_size
    out = {
        "frames": np.empty((rollouts, T, 3, S, S), np.uint8),
        "actions": np.empty((rollouts, T, 3), np.float32),
        "rewards": np.empty((rollouts, T), np.float32),
        "tips": np.empty((rollouts, T, 3), np.float32),
        "targets": np.empty((rollouts, 3), np.float32),
        "corners": targets.astype(np.int64),
    }
    if centres is not None:  # a region scene: which rollouts drew their target's point
        out["drawn"] = targets >= len(scene.named_targets)
    with ReachEnv(viewpoint, scene) as env:
        camera = env.camera()
        for r in range(rollouts):
            episode_start(env, targets, centres, r)
            out["targets"][r] = env.target
            actions = brownian_actions(rng, T, scene.max_step)
            out["actions"][r] = actions
            states = []
            for t in range(T):
                states.append(env.state())  # the observation before action t
                out["tips"][r, t] = env.tip
                env.apply(actions[t])
                out["rewards"][r, t] = env.reward()
            # the state after the last action is drawn and dropped: rollouts were always
            # rendered T + 1 times, and TinyRenderer's draws alternate (vpopt.scene.render)
            states.append(env.state())
            out["frames"][r] = env.renderer.render_batch(states, camera)[:T]
            if progress:
                progress(1)
    return out


def split_rollouts(targets: np.ndarray, heldout_fraction: float, rng: np.random.Generator
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Indices of train and held-out rollouts, split by rollout and stratified by target.

    Every target keeps at least one rollout on each side, so the held-out loss and the
    latent probe see all targets (``targets``: the rollouts' target indices, the data's
    ``corners``).
    """
    train, held = [], []
    for target in np.unique(targets):
        idx = rng.permutation(np.flatnonzero(targets == target))
        if idx.size < 2:
            raise ValueError(f"target {target} has {idx.size} rollout(s); need at least 2")
        k = min(idx.size - 1, max(1, int(round(idx.size * heldout_fraction))))
        held.append(idx[:k])
        train.append(idx[k:])
    return np.sort(np.concatenate(train)), np.sort(np.concatenate(held))
