"""f(theta, phi): ``evaluate(viewpoint, seed, budget, runs_dir, scene) -> RunResult``.

The paper's pipeline, one stage after another, each cached in the run directory:

1. ``data.npz``    random-exploration rollouts rendered from the viewpoint
2. ``vae.ckpt``    the VAE (checked for collapse; its latents probed for target and tip)
3. ``mdrnn.ckpt``  the MDN-RNN on the VAE's latent means
4. ``cma.pkl``     the CMA-ES state, saved every ``checkpoint_every`` generations
5. ``result.json`` the finished ``RunResult``

The run directory is ``runs_dir/<key>``, the key hashing (viewpoint, seed, budget, scene, code
version). A finished run returns its stored result; a killed one resumes from its last
stage file and, since every random stream is derived from ``seed`` through one
``numpy.random.SeedSequence`` and checkpoints carry their RNG state, ends with the score an
uninterrupted run would have had. A file that fails its digest is redone, and so is every
stage after it. torch runs single-threaded so that seeds can run side by side in processes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vpopt.objective.budget import Budget
from vpopt.objective.cache import code_version, load_json, run_key, save_json
from vpopt.objective.data import split_rollouts
from vpopt.objective.progress import Bars
from vpopt.objective.references import normalise, references
from vpopt.objective.result import RunResult, package_versions, top_quartile_mean
from vpopt.objective.stages import STAGES
from vpopt.scene.config import SceneConfig
from vpopt.scene.viewpoint import Viewpoint

_STREAMS = ("data", "split", "vae", "mdrnn", "cma")


def run_payload(viewpoint: Viewpoint, seed: int, budget: Budget, scene: SceneConfig) -> dict:
    return {"viewpoint": viewpoint.to_dict(), "seed": int(seed), "budget": budget.to_dict(),
            "scene": scene.to_dict(), "code": code_version()}


def run_dir_for(viewpoint: Viewpoint, seed: int, budget: Budget, scene: SceneConfig,
                runs_dir: Path) -> Path:
    return Path(runs_dir) / run_key(run_payload(viewpoint, seed, budget, scene))


def _streams(seed: int) -> dict[str, np.random.SeedSequence]:
    if not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return dict(zip(_STREAMS, np.random.SeedSequence(int(seed)).spawn(len(_STREAMS)), strict=True))


def _int_seed(ss: np.random.SeedSequence) -> int:
    return int(ss.generate_state(1, np.uint32)[0])


def evaluate(viewpoint: Viewpoint, seed: int, budget: Budget, runs_dir: Path | str,
             scene: SceneConfig | None = None, progress: bool = False) -> RunResult:
    """Score one viewpoint for one seed at one budget (the paper's Table III score)."""
    import torch

    from vpopt.objective import stages

    torch.set_num_threads(1)
    scene = scene or SceneConfig()
    runs_dir = Path(runs_dir)
    payload = run_payload(viewpoint, seed, budget, scene)
    key = run_key(payload)
    run_dir = runs_dir / key
    stored = load_json(run_dir / "result.json")
    if stored is not None:
        result = RunResult.from_dict(stored)
        result.cached = True
        return result
    ss = _streams(seed)
    bars = Bars(enabled=progress, label=f"{viewpoint.label()} seed={seed} [{budget.name}]")
    run_dir.mkdir(parents=True, exist_ok=True)
    save_json(run_dir / "run.json", payload)
    data, t_data = stages.data_stage(run_dir, viewpoint, scene, budget, ss["data"], bars)
    train_idx, held_idx = split_rollouts(data["corners"], budget.heldout_fraction,
                                         np.random.default_rng(ss["split"]))
    vae, vae_meta = stages.vae_stage(run_dir, data, train_idx, held_idx, budget,
                                     _int_seed(ss["vae"]), bars)
    latents = stages.latents(vae, data["frames"])
    probe = stages.probe(latents, data, train_idx, held_idx, budget)
    mdrnn, mdrnn_meta = stages.mdrnn_stage(run_dir, latents, data, train_idx, held_idx,
                                           budget, _int_seed(ss["mdrnn"]), bars)
    refs = references(scene, budget, runs_dir)
    state, t_cma = stages.controller_stage(run_dir, viewpoint, scene, vae, mdrnn, budget,
                                           ss["cma"], bars)
    score = top_quartile_mean([r for _, r in state.curve])
    result = RunResult(
        viewpoint=viewpoint.to_dict(), seed=int(seed), budget=budget.to_dict(),
        scene=scene.to_dict(), score=score, curve=list(state.curve),
        timings={"data": t_data, "vae": vae_meta["seconds"], "mdrnn": mdrnn_meta["seconds"],
                 "controller": t_cma},
        versions=package_versions(), references=refs, normalised_score=normalise(score, refs),
        probe=probe, run_dir=str(run_dir), cache_key=key,
        checkpoints={name: str(run_dir / name) for name in STAGES[:4]},
    )
    save_json(run_dir / "result.json", result.to_dict())
    return result

