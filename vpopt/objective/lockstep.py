"""Evaluate a whole CMA-ES population in lockstep: one batched encoder and LSTM call a frame.

``PopulationEvaluator`` owns ``P x E`` envs (one PyBullet client each, for IK only, built once
and reused for every generation) and one renderer they share, with one lane per env:
candidate ``p``'s episode ``e`` runs in env ``p * E + e`` with the scene's target
``targets[e]`` (an index). Every frame it draws all envs' states in one ``render_batch``
call, encodes the images in one VAE call ``(N, 3, 64, 64) -> mu (N, 32)`` (a
``FrameEncoder``: bf16 + ``channels_last`` where the budget's precision resolves to bf16),
computes all actions in one batched controller call ``(P, E, 288) -> (P, E, 3)``, moves
every arm, and advances all LSTM states in one ``MDRNNCell`` step ``(N, 35) -> h (N, 256)``.
Rendering stays the floor; the rest is amortised across the batch. Lane ``i`` draws env
``i``'s frames, as env ``i``'s own client did before the renderer was shared, so every
image is bit for bit what it was (``vpopt.scene.render``: TinyRenderer's draws alternate).

Image-blind mode (``blind=True``) feeds the controller a constant zero input instead of
``(mu, h)`` and skips rendering: the reference for "what can be done without seeing".

``evaluate_naive`` runs the same code one candidate and one episode at a time (batch 1): the
baseline the benchmark compares against.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import numpy as np
import torch

from vpopt.scene.config import SceneConfig
from vpopt.scene.env import ReachEnv
from vpopt.scene.interfaces import Camera
from vpopt.scene.render import make_renderer
from vpopt.scene.task import EpisodeTargets
from vpopt.scene.viewpoint import Viewpoint
from vpopt.worldmodel.compute import FrameEncoder
from vpopt.worldmodel.controller import population_actions
from vpopt.worldmodel.mdrnn import MDRNNCell
from vpopt.worldmodel.vae import VAE

LATENT, HIDDEN = 32, 256


class PopulationEvaluator:
    """Totals of ``(P, E)`` episodes for a ``(P, 867)`` parameter batch; see the module doc.

    ``targets``: one per episode ``e``, a scene's target index or a drawn centre ``(3,)``
    (``vpopt.scene.task.episode_targets``; target names are accepted and looked up in
    the scene, for callers written before indices)."""

    def __init__(self, viewpoint: Viewpoint, scene: SceneConfig, vae: VAE | None,
                 cell: MDRNNCell | None, targets: Sequence[int | str], max_candidates: int,
                 blind: bool = False, device: str = "cpu", precision: str = "fp32") -> None:
        if not blind and (vae is None or cell is None):
            raise ValueError("an image-based evaluator needs a VAE and an MDN-RNN cell")
        self.scene, self.cell, self.blind = scene, cell, blind
        self.encoder = None if blind else FrameEncoder(vae, device, precision)
        self.targets = [scene.target_index(t) if isinstance(t, str) else
                        np.asarray(t, float) if np.ndim(t) else int(t) for t in targets]
        n = max_candidates * len(self.targets)
        # one lane per env: env i's frames are drawn by client i, as when each env rendered
        # itself (vpopt.scene.render: TinyRenderer's draws alternate); a blind one never draws
        self.renderer = None if blind else make_renderer(scene, lanes=n)
        self.envs = [ReachEnv(viewpoint, scene, renderer=self.renderer) for _ in range(n)]
        self.camera = Camera.from_viewpoint(viewpoint, scene.look_at, scene.fov,
                                            scene.image_size)
        self.frames_run, self.seconds = 0, 0.0

    def close(self) -> None:
        for env in self.envs:
            env.close()
        if self.renderer is not None:
            self.renderer.close()

    def __enter__(self) -> PopulationEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def evaluate(self, params: np.ndarray) -> np.ndarray:
        """Episode totals ``(P, E)`` for ``params (P, 867)``, ``P <= max_candidates``."""
        params = np.atleast_2d(np.asarray(params, dtype=np.float32))
        p, e = params.shape[0], len(self.targets)
        if p * e > len(self.envs):
            raise ValueError(f"{p} candidates exceed the {len(self.envs) // e} this was built for")
        envs = self.envs[: p * e]
        return self._run(torch.from_numpy(params), envs, self.targets * p).reshape(p, e)

    def _render(self, envs: list[ReachEnv]) -> np.ndarray:
        return self.renderer.render_batch([env.state() for env in envs], self.camera)

    def first_latents(self) -> torch.Tensor:
        """VAE means of each target's first frame, ``(E, 32)`` (where dreams start)."""
        if self.encoder is None:
            raise ValueError("an image-blind evaluator has no latents")
        envs = self.envs[: len(self.targets)]
        for env, target in zip(envs, self.targets, strict=True):
            env.start_episode(target)
        return self.encoder(self._render(envs))

    def evaluate_naive(self, params: np.ndarray) -> np.ndarray:
        """Same totals, one candidate and one episode at a time (benchmark baseline)."""
        params = np.atleast_2d(np.asarray(params, dtype=np.float32))
        out = np.empty((params.shape[0], len(self.targets)))
        for i, theta in enumerate(torch.from_numpy(params)):
            for j, target in enumerate(self.targets):
                out[i, j] = self._run(theta[None], self.envs[:1], [target])[0]
        return out

    @torch.no_grad()
    def _run(self, params: torch.Tensor, envs: list[ReachEnv], targets: list) -> np.ndarray:
        start = time.perf_counter()
        n, p = len(envs), params.shape[0]
        for env, target in zip(envs, targets, strict=True):
            env.start_episode(target)
        images = None if self.blind else self._render(envs)
        totals = np.zeros(n)
        h = c = torch.zeros(n, HIDDEN)
        zero_input = torch.zeros(p, n // p, LATENT + HIDDEN)
        for t in range(self.scene.episode_frames):
            if self.blind:
                x = zero_input
            else:
                mu = self.encoder(images)
                x = torch.cat([mu, h], dim=1).view(p, n // p, LATENT + HIDDEN)
            actions = population_actions(params, x, self.scene.max_step).reshape(n, 3)
            acts = actions.numpy().astype(np.float64)
            for i, env in enumerate(envs):
                env.apply(acts[i])
                totals[i] += env.reward()
            if not self.blind:
                h, c = self.cell.step(mu, actions, (h, c))
                if t + 1 < self.scene.episode_frames:
                    images = self._render(envs)
        self.frames_run += n * self.scene.episode_frames
        self.seconds += time.perf_counter() - start
        return totals


@contextmanager
def evaluator_pair(viewpoint: Viewpoint, scene: SceneConfig, vae: VAE | None,
                   cell: MDRNNCell | None, episodes: EpisodeTargets, popsize: int,
                   blind: bool = False, device: str = "cpu", precision: str = "fp32"
                   ) -> Iterator[tuple[PopulationEvaluator, PopulationEvaluator]]:
    """``(fitness, evaluation)`` evaluators of one seed's episodes
    (``vpopt.scene.task.episode_targets``): the same object where the episodes are
    shared (a scene with no region), else a one-candidate evaluator of the held-out
    targets beside the ``popsize`` one."""
    def make(targets: tuple, candidates: int) -> PopulationEvaluator:
        return PopulationEvaluator(viewpoint, scene, vae, cell, list(targets), candidates,
                                   blind=blind, device=device, precision=precision)

    with make(episodes.fitness, popsize) as ev:
        if episodes.shared:
            yield ev, ev
            return
        with make(episodes.evaluation, 1) as held:
            yield ev, held
