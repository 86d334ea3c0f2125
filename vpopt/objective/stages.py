"""The stages of one run, each loading its cached file or computing and saving it.

Every stage takes the run directory; a stage that has to recompute removes its own file and
every later one first (``invalidate_from``), so a stale checkpoint is never combined with a
fresh upstream result.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from vpopt.objective import cmaes
from vpopt.objective.budget import Budget
from vpopt.objective.cache import load_npz, remove, save_npz
from vpopt.objective.data import collect
from vpopt.objective.dream import DreamEvaluator, DreamFitness
from vpopt.objective.lockstep import evaluator_pair
from vpopt.objective.progress import Bars
from vpopt.objective.references import N_PARAMS
from vpopt.objective.warmstart import choose_start, fit_reward_gradient, lstm_states
from vpopt.scene.config import SceneConfig
from vpopt.scene.task import EpisodeTargets, episode_targets
from vpopt.scene.viewpoint import Viewpoint
from vpopt.worldmodel.checkpoint import CorruptCheckpointError, load_checkpoint, save_checkpoint
from vpopt.worldmodel.compute import FrameEncoder
from vpopt.worldmodel.mdrnn import MDRNN
from vpopt.worldmodel.probe import (
    probe_latents,
    probe_pixels,
    probe_pixels_target,
    probe_target,
)
from vpopt.worldmodel.train_mdrnn import train_mdrnn
from vpopt.worldmodel.train_vae import train_vae
from vpopt.worldmodel.vae import VAE

STAGES = ("data.npz", "vae.ckpt", "mdrnn.ckpt", "cma.pkl", "result.json")


def invalidate_from(run_dir: Path, stage: str) -> None:
    for name in STAGES[STAGES.index(stage):]:
        remove(run_dir / name)


def data_stage(run_dir: Path, viewpoint: Viewpoint, scene: SceneConfig, budget: Budget,
               ss: np.random.SeedSequence, bars: Bars) -> tuple[dict, float]:
    path = run_dir / "data.npz"
    data = load_npz(path)
    if data is not None:
        return data, float(data["seconds"])
    invalidate_from(run_dir, "data.npz")
    start = time.perf_counter()
    with bars.bar("data", budget.rollouts, "rollout") as tick:
        data = collect(viewpoint, scene, budget.rollouts, np.random.default_rng(ss), tick)
    data["seconds"] = np.array(time.perf_counter() - start)
    save_npz(path, **data)
    return data, float(data["seconds"])


def _model_stage(run_dir: Path, name: str, cls: type, bars: Bars, epochs: int,
                 train: Callable[[Callable[..., None]], tuple],
                 extra: dict | None = None) -> tuple:
    """Load ``run_dir/name`` if it verifies, else ``train(tick)`` under an epoch bar and save.

    Returns ``(model in eval mode, meta)``; meta holds the training seconds and history,
    and ``extra``'s items when given (a retry's record, ``vpopt.objective.vae_attempts``).
    """
    path = run_dir / name
    try:
        model, meta = load_checkpoint(path, cls)
        return model.eval(), meta
    except (FileNotFoundError, CorruptCheckpointError):
        invalidate_from(run_dir, name)
    start = time.perf_counter()
    with bars.bar(cls.__name__, epochs, "epoch") as tick:
        model, history = train(tick)
    meta = {"seconds": time.perf_counter() - start, "history": history, **(extra or {})}
    save_checkpoint(path, model, meta)
    return model.eval(), meta


def vae_stage(run_dir: Path, data: dict, train_idx: np.ndarray, held_idx: np.ndarray,
              budget: Budget, seed: int, bars: Bars,
              attempts: dict | None = None) -> tuple[VAE, dict]:
    """The VAE from ``seed``; ``attempts`` (a retry's record) goes into a trained
    checkpoint's meta under ``"attempts"``, read back by ``vae_attempts_record``."""
    frames = data["frames"]
    return _model_stage(run_dir, "vae.ckpt", VAE, bars, budget.vae_epochs, lambda tick: train_vae(
        frames[train_idx], frames[held_idx], budget, seed,
        lambda e, n, m: tick(heldout=f"{m['heldout_loss']:.1f}"),
        check_collapse=budget.check_collapse,
        precision=budget.train_precision, kernels=budget.vae_kernels),
        extra=None if attempts is None else {"attempts": attempts})


def vae_attempts_record(run_dir: Path) -> dict:
    """The retry record in ``run_dir``'s VAE checkpoint (``{}`` for none, or no file)."""
    try:
        return load_checkpoint(run_dir / "vae.ckpt", VAE)[1].get("attempts", {})
    except (FileNotFoundError, CorruptCheckpointError):
        return {}


def latents(vae: VAE, frames: np.ndarray, budget: Budget) -> np.ndarray:
    """VAE means for every frame, ``(R, T, 3, 64, 64) -> (R, T, 32)``, encoded as the
    controller's frames will be (the budget's device and precision)."""
    return FrameEncoder(vae, budget.device, budget.precision).encode_all(frames)


def probe(z: np.ndarray, data: dict, train_idx: np.ndarray, held_idx: np.ndarray) -> dict:
    """Can the target's corner and the tip be read off the latent mean? (held-out frames;
    the budget's ``probe_min_accuracy`` is applied by ``vpopt.objective.vae_attempts``).
    Region data (``"drawn"`` in ``data``): where the target is (``target_r2``,
    ``target_rmse``; ``probe_target``), the tip's R^2, and the corner probe only where
    the scene has two places or more."""
    T = z.shape[1]
    corners = np.repeat(data["corners"][:, None], T, axis=1)
    if "drawn" not in data:
        return probe_latents(z[train_idx], corners[train_idx], data["tips"][train_idx],
                             z[held_idx], corners[held_idx], data["tips"][held_idx],
                             n_classes=None)
    out = dict(probe_target(z[train_idx], data["targets"][train_idx], z[held_idx],
                            data["targets"][held_idx]))
    tips = probe_target(z[train_idx], data["tips"][train_idx], z[held_idx],
                        data["tips"][held_idx])
    out["tip_r2"] = tips["target_r2"]
    if len(np.unique(data["corners"])) > 1:
        out.update({k: v for k, v in probe_latents(
            z[train_idx], corners[train_idx], data["tips"][train_idx], z[held_idx],
            corners[held_idx], data["tips"][held_idx], n_classes=None).items()
            if k in ("corner_accuracy", "chance")})
    out.update(n_train=int(train_idx.size * T), n_heldout=int(held_idx.size * T))
    return out


def pixel_probe(data: dict, train_idx: np.ndarray, held_idx: np.ndarray) -> dict:
    """What the run's frames show: the corner probe on their pixels (held-out rollouts;
    ``vpopt.worldmodel.probe.probe_pixels``), the reference of ``probe_reference``; for
    region data where the target is (``probe_pixels_target``: ``target_r2``)."""
    frames, corners = data["frames"], data["corners"]
    if "drawn" in data:
        return probe_pixels_target(frames[train_idx], data["targets"][train_idx],
                                   frames[held_idx], data["targets"][held_idx])
    return probe_pixels(frames[train_idx], corners[train_idx], frames[held_idx],
                        corners[held_idx])


def mdrnn_stage(run_dir: Path, z: np.ndarray, data: dict, train_idx: np.ndarray,
                held_idx: np.ndarray, budget: Budget, seed: int, bars: Bars) -> tuple[MDRNN, dict]:
    a, r = data["actions"], data["rewards"]
    return _model_stage(run_dir, "mdrnn.ckpt", MDRNN, bars, budget.mdrnn_epochs,
                        lambda tick: train_mdrnn(
                            z[train_idx], a[train_idx], r[train_idx], z[held_idx], a[held_idx],
                            r[held_idx], budget, seed,
                            lambda e, n, m: tick(heldout=f"{m['heldout_loss']:.2f}")))


def reward_model_start(mdrnn: MDRNN, z: np.ndarray, data: dict, scene: SceneConfig,
                       budget: Budget, evaluate: cmaes.Evaluate) -> tuple[np.ndarray, dict]:
    """CMA-ES's starting mean from the rollouts' observed rewards (``vpopt.objective.
    warmstart``): fit on every rollout, the gain chosen by one real evaluation each."""
    h = lstm_states(mdrnn, z, data["actions"])
    inputs = np.concatenate([z, h], axis=-1)
    direction = fit_reward_gradient(inputs, data["actions"], data["rewards"], scene.max_step,
                                    budget.init_ridge)
    return choose_start(direction, evaluate)


def controller_stage(run_dir: Path, viewpoint: Viewpoint, scene: SceneConfig, vae: VAE,
                     mdrnn: MDRNN, budget: Budget, ss: np.random.SeedSequence,
                     bars: Bars, z: np.ndarray | None = None,
                     data: dict | None = None,
                     episodes: EpisodeTargets | None = None) -> tuple[cmaes.CMAState, dict]:
    """Train the controller (in the scene or in the dream); returns the state and a record
    of the work done (``seconds``, real ``frames``, dream ``agent_steps``).

    ``episodes``: the fitness and evaluation episodes (``vpopt.scene.task.
    episode_targets``; default, for a scene with no region only: every target once for
    both).
    Where they differ (a region scene), the logged evaluations run the held-out targets
    in an evaluator of their own, and the reward model's start is chosen on fitness.

    ``budget.controller_init = "reward_model"`` needs the rollouts' latents ``z`` and
    ``data`` (their actions and rewards) to choose where CMA-ES starts."""
    if budget.controller_init == "reward_model" and (z is None or data is None):
        raise ValueError("controller_init = 'reward_model' needs the rollouts' latents and data")
    if episodes is None and scene.has_regions:
        raise ValueError("a region scene's controller needs its seed's episodes "
                         "(vpopt.scene.task.episode_targets(scene, seed))")
    start = time.perf_counter()
    episodes = episodes or episode_targets(scene, 0)
    cma_ss, dream_ss = ss.spawn(2) if budget.controller_training == "dream" else (ss, None)
    with evaluator_pair(viewpoint, scene, vae, mdrnn.cell(), episodes, budget.popsize,
                        device=budget.device, precision=budget.precision) as (ev, held):
        fitness, dream = cmaes.real_fitness(ev.evaluate), None
        if dream_ss is not None:
            dream = DreamEvaluator(mdrnn, ev.first_latents(), scene.max_step,
                                   scene.episode_frames, budget.dream_temperature,
                                   budget.dream_rollouts,
                                   int(dream_ss.generate_state(1, np.uint32)[0]),
                                   ev.encoder.precision)
            fitness = DreamFitness(dream, ev.evaluate, budget)
        resumed = cmaes.load_state(run_dir / "cma.pkl")
        done = resumed.generation if resumed else 0
        x0 = None
        if budget.controller_init == "reward_model":
            def x0():
                mean, record = reward_model_start(mdrnn, z, data, scene, budget, ev.evaluate)
                if held is not ev:  # the start's score on the held-out targets (G = 0)
                    record = {**record, "heldout_total": float(
                        held.evaluate(np.asarray(mean)[None]).mean())}
                return mean, record
        with bars.bar("CMA-ES", budget.generations, "gen") as tick:
            tick(done)
            state = cmaes.train(fitness, held.evaluate, N_PARAMS, budget, cma_ss,
                                run_dir / "cma.pkl",
                                lambda g, r: tick(reward=f"{r:.2f}"), x0=x0)
        both = (ev,) if held is ev else (ev, held)
        work = {"seconds": time.perf_counter() - start,
                "frames": sum(e.frames_run for e in both),
                "scene_seconds": sum(e.seconds for e in both),
                "agent_steps": dream.steps_run if dream else 0,
                "dream_seconds": dream.seconds if dream else 0.0,
                "generations_run": state.generation - done}
    return state, work

