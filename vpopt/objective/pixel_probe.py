"""The pixel probe: how well a view's raw pixels give the vector from the tip to the target.

**It uses simulator state.** The regression target is ``x_target - x_tip`` in metres,
read from the simulator for every frame; the agent never sees it. So the probe measures
what a view *shows* (whether the target and the tip can be told from its pixels, by a
fixed, cheap regressor), not what the World-Models agent *learns* from it (a VAE that
must keep the target through a 32-d bottleneck, an MDN-RNN, a linear controller trained
by CMA-ES on rewards alone). A view can show everything and still be learned badly; see
docs/fidelity.md.

Recipe, per seed (once, shared by every view):

1. ``settings.rollouts`` Brownian-walk episodes (``vpopt.objective.data.brownian_actions``,
   targets dealt round-robin then shuffled, as the pipeline's data are), simulated
   without rendering; from each, ``T // stride`` frames (every ``stride``-th frame from a
   random offset) are kept as ``SceneState``\\ s with their targets
   ``y = x_target - x_tip`` ``(N, 3)``, ``N = rollouts * (T // stride)``.
2. Rollouts are dealt to ``folds`` cross-validation folds, stratified by target: every
   frame is predicted by a model that saw no frame of its episode (held out by episode).

Per view:

3. The states are drawn by the scene's renderer (``render_batch``) at ``image_size``
   pixels: ``X`` uint8 ``(N, 3, S, S)`` -> float ``(N, 3 S^2)`` in ``[0, 1]``.
4. ``Z = PCA(components, whiten=True)(X)`` (fitted on all N images: PCA is
   unsupervised, it never sees ``y``), then random ReLU features
   ``F = [Z, max(0, Z W + b)]``, ``W ~ N(0, 1/components)`` ``(components, features)``,
   ``b ~ N(0, 1)``, drawn from the seed (the same for every view of a seed).
5. ``Ridge(ridge)`` from ``F`` to ``y``, out-of-fold predictions ``y_hat``
   (``sklearn.model_selection.cross_val_predict``).

Score (higher is better): ``-RMSE = -sqrt(mean_i ||y_hat_i - y_i||^2)`` metres. The
result also holds ``r2`` (``1 - SSE / SST``, variance-weighted over x, y, z) and the
image-blind RMSE of predicting each fold's training mean (``blind_rmse``, about 0.58 m).

Everything is deterministic in ``(scene, viewpoint, seed, settings)``; BLAS runs on one
thread (threadpoolctl), so a score does not depend on how many processes share the
machine. The batched :func:`pixel_probe_map` returns, bit for bit, what the per-view
objective returns: each view draws an even number of images (one extra draw if ``N`` is
odd), so TinyRenderer's draw parity (``vpopt.scene.render``) starts every view alike.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np
from sklearn.decomposition import PCA
from sklearn.linear_model import Ridge
from sklearn.metrics import r2_score
from sklearn.model_selection import PredefinedSplit, cross_val_predict

from vpopt.scene.config import SceneConfig
from vpopt.scene.interfaces import Camera, SceneState
from vpopt.scene.viewpoint import Viewpoint

#: mixed into every seed, so the probe's streams are not the pipeline's
PIXEL_STREAM = 0x70697865


@dataclass(frozen=True)
class ProbeSettings:
    """What one pixel probe computes; part of its run key. Defaults: 2,000 frames at 32 px."""

    rollouts: int = 200
    stride: int = 5
    image_size: int = 32
    components: int = 128
    features: int = 1024
    ridge: float = 10.0
    folds: int = 5

    def __post_init__(self) -> None:
        for key in ("rollouts", "stride", "image_size", "components", "folds"):
            if not isinstance(getattr(self, key), int) or getattr(self, key) < 1:
                raise ValueError(f"ProbeSettings.{key} must be a positive integer, "
                                 f"got {getattr(self, key)!r}")
        if self.features < 0 or not self.ridge > 0 or self.folds < 2:
            raise ValueError(f"ProbeSettings needs features >= 0, ridge > 0, folds >= 2; got "
                             f"{self.features}, {self.ridge}, {self.folds}")
        if self.rollouts < 2 * self.folds:
            raise ValueError(f"ProbeSettings.rollouts ({self.rollouts}) must be at least "
                             f"2 x folds ({self.folds})")

    def to_dict(self) -> dict:
        return asdict(self)


#: Half the default's CPU per view (0.91 against 1.93 CPU s, measured side by side in
#: docs/fidelity.md) for a screen on a shared machine: 1,500 frames at 24 px, 512 features.
FAST_SETTINGS = ProbeSettings(rollouts=150, image_size=24, features=512)


@dataclass(frozen=True)
class ProbeRollouts:
    """One seed's frames: ``states`` (N), ``deltas`` ``(N, 3)`` = target - tip (metres),
    ``rollout`` ``(N,)`` episode index, ``fold`` ``(N,)`` cross-validation fold."""

    states: tuple[SceneState, ...]
    deltas: np.ndarray
    rollout: np.ndarray
    fold: np.ndarray
    seconds: float
    cpu_seconds: float


def _streams(seed: int) -> list[np.random.SeedSequence]:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return np.random.SeedSequence([PIXEL_STREAM, int(seed)]).spawn(3)


def _deal_folds(targets: np.ndarray, folds: int, rng: np.random.Generator) -> np.ndarray:
    """Fold of each rollout ``(R,)``: each target's rollouts shuffled and dealt in turn."""
    fold = np.empty(len(targets), np.int64)
    start = 0
    for target in np.unique(targets):
        idx = rng.permutation(np.flatnonzero(targets == target))
        fold[idx] = (start + np.arange(idx.size)) % folds
        start += idx.size
    return fold


@functools.lru_cache(maxsize=4)
def simulate_rollouts(scene: SceneConfig, seed: int, settings: ProbeSettings) -> ProbeRollouts:
    """Step ``settings.rollouts`` random episodes (no rendering); see the module doc.

    Cached per process: a screen of many views simulates once per seed."""
    from vpopt.objective.data import brownian_actions, deal_targets, episode_start
    from vpopt.scene.env import ReachEnv

    ss_roll, ss_fold, _ = _streams(seed)
    rng, start, cpu = np.random.default_rng(ss_roll), time.perf_counter(), time.process_time()
    n, T = settings.rollouts, scene.episode_frames
    targets, centres = deal_targets(scene, n, rng)
    keep = max(T // settings.stride, 1)
    states, deltas, rollout = [], [], []
    with ReachEnv(Viewpoint(0.0, 45.0), scene) as env:
        for r in range(n):
            episode_start(env, targets, centres, r)
            actions = brownian_actions(rng, T, scene.max_step)
            offset = int(rng.integers(T - settings.stride * (keep - 1)))
            frames = set((offset + settings.stride * np.arange(keep)).tolist())
            for t in range(T):
                if t in frames:
                    states.append(env.state())
                    deltas.append(env.target - env.tip)
                    rollout.append(r)
                env.apply(actions[t])
    rollout_arr = np.asarray(rollout, np.int64)
    fold = _deal_folds(targets, settings.folds, np.random.default_rng(ss_fold))[rollout_arr]
    return ProbeRollouts(tuple(states), np.asarray(deltas, np.float64), rollout_arr, fold,
                         time.perf_counter() - start, time.process_time() - cpu)


def random_features(z: np.ndarray, seed: int, features: int) -> np.ndarray:
    """``[z, max(0, z W + b)]``: ``z (N, C)`` -> ``(N, C + features)``, ``W``, ``b`` from
    the seed's feature stream (``W ~ N(0, 1/C)``, ``b ~ N(0, 1)``)."""
    rng = np.random.default_rng(_streams(seed)[2])
    c = z.shape[1]
    w = rng.normal(0.0, 1.0 / np.sqrt(c), (c, features)).astype(z.dtype)
    b = rng.normal(0.0, 1.0, features).astype(z.dtype)
    return np.concatenate([z, np.maximum(z @ w + b, 0.0)], axis=1)


def probe_images(images: np.ndarray, rollouts: ProbeRollouts, seed: int,
                 settings: ProbeSettings) -> dict[str, float]:
    """Fit and score the probe on one view's ``images`` ``(N, 3, S, S)`` uint8.

    Returns ``{"score" = -rmse, "rmse", "r2", "blind_rmse", "n_frames"}`` (metres)."""
    from threadpoolctl import threadpool_limits

    x = images.reshape(len(images), -1).astype(np.float32) / np.float32(255.0)
    y = rollouts.deltas
    with threadpool_limits(limits=1):
        k = min(settings.components, x.shape[0] - 1, x.shape[1])
        pca = PCA(k, whiten=True, svd_solver="randomized", random_state=0)
        z = pca.fit_transform(x)
        feats = random_features(z, seed, settings.features)
        cv = PredefinedSplit(rollouts.fold)
        pred = cross_val_predict(Ridge(alpha=settings.ridge), feats, y, cv=cv)
    blind = np.empty_like(y)
    for f in range(settings.folds):
        held = rollouts.fold == f
        blind[held] = y[~held].mean(axis=0)
    rmse = float(np.sqrt(np.mean(np.sum((pred - y) ** 2, axis=1))))
    return {"score": -rmse, "rmse": rmse,
            "r2": float(r2_score(y, pred, multioutput="variance_weighted")),
            "blind_rmse": float(np.sqrt(np.mean(np.sum((blind - y) ** 2, axis=1)))),
            "n_frames": int(len(y))}


def _probe_views(scene: SceneConfig, viewpoints: Sequence[Viewpoint], seed: int,
                 settings: ProbeSettings, tick: Callable[[int], None] | None = None
                 ) -> list[dict[str, float]]:
    """:func:`probe_images` for each view, drawn by one renderer; adds ``render_s``,
    ``fit_s`` and ``simulate_s`` (the seed's simulation, shared by the views; wall
    seconds) and ``cpu_s`` (this process's CPU seconds for the view's render and fit)."""
    from vpopt.scene.render import make_renderer

    rollouts = simulate_rollouts(scene, int(seed), settings)
    states = list(rollouts.states)
    pad = states[:1] if len(states) % 2 else []  # keep the renderer's draw parity even
    out = []
    with make_renderer(scene) as renderer:
        for vp in viewpoints:
            t0, c0 = time.perf_counter(), time.process_time()
            camera = Camera.from_viewpoint(vp, scene.look_at, scene.fov, settings.image_size)
            images = renderer.render_batch(states + pad, camera)[:len(states)]
            t1 = time.perf_counter()
            row = probe_images(images, rollouts, int(seed), settings)
            row.update(render_s=t1 - t0, fit_s=time.perf_counter() - t1,
                       simulate_s=rollouts.seconds, simulate_cpu_s=rollouts.cpu_seconds,
                       cpu_s=time.process_time() - c0)
            out.append(row)
            if tick:
                tick(1)
    return out


def pixel_probe_details(scene: SceneConfig, viewpoints: Sequence[Viewpoint], seed: int,
                        settings: ProbeSettings = ProbeSettings(), n_jobs: int = 1,
                        progress: Callable[[int], None] | None = None, chunk: int = 8
                        ) -> list[dict[str, float]]:
    """Every view's probe record (see :func:`probe_images`), in order; ``n_jobs``
    processes (joblib), each simulating the seed once and drawing chunks of ``chunk``
    views. ``progress(n)`` is called as views finish."""
    views = list(viewpoints)
    if n_jobs <= 1 or len(views) <= 1:
        return _probe_views(scene, views, seed, settings, progress)
    from joblib import Parallel, delayed

    chunks = [views[i:i + chunk] for i in range(0, len(views), chunk)]
    rows: list[dict[str, float]] = []
    jobs = (delayed(_probe_views)(scene, part, int(seed), settings) for part in chunks)
    for part in Parallel(n_jobs=n_jobs, return_as="generator")(jobs):
        rows.extend(part)
        if progress:
            progress(len(part))
    return rows


def pixel_probe_map(scene: SceneConfig, viewpoints: Sequence[Viewpoint], seed: int,
                    settings: ProbeSettings = ProbeSettings(), n_jobs: int = 1,
                    progress: Callable[[int], None] | None = None) -> np.ndarray:
    """The screen: probe scores ``(V,)`` (``-RMSE``, metres, higher is better) of
    ``viewpoints`` for one seed, the rollouts simulated once and drawn from every view.
    Equal to ``pixel_probe.evaluate(spec, viewpoint, seed).score`` view by view."""
    rows = pixel_probe_details(scene, viewpoints, seed, settings, n_jobs, progress)
    return np.array([row["score"] for row in rows], dtype=np.float64)
