"""f(theta, phi): the world-model objective, ``WORLD_MODEL`` (``vpopt.objective:evaluate``).

``WORLD_MODEL.evaluate(spec, viewpoint, seed) -> RunResult`` (the ``Objective`` contract
of :mod:`vpopt.objective.base`), also callable as ``evaluate(viewpoint, seed, budget,
runs_dir, scene)``.

The paper's pipeline, one stage after another, each cached in the run directory:

1. ``data.npz``    random-exploration rollouts rendered from the viewpoint
2. ``vae.ckpt``    the VAE (checked for collapse; its latents probed for target and tip)
3. ``mdrnn.ckpt``  the MDN-RNN on the VAE's latent means
4. ``cma.pkl``     the CMA-ES state, saved every ``checkpoint_every`` generations
5. ``result.json`` the finished ``RunResult``

The controller trains in the scene (``budget.controller_training = "real"``, the paper) or
inside the MDN-RNN (``"dream"``, ``vpopt.objective.dream``); either way its logged
evaluations run in the scene, so the score keeps the paper's definition.

A VAE that collapses is retrained from the next derived seed, up to ``budget.vae_attempts``
times; if every attempt collapses the run is still returned and stored, with
``status = "collapsed"`` and the image-blind reference as its score (the agent sees
nothing), so no run is ever dropped and a search learns that the viewpoint is hard.

The run directory is ``runs_dir/<key>``, the key hashing (viewpoint, seed, budget, scene, the
objective's declared ``version``, the versions of the packages that compute f, the resolved
device and precision). A finished run returns its stored result, found under any
resolution the budget's ``auto`` settings admit (``cache.finished_run``: a run finished in
bf16 on a CPU with AMX answers the same request on one without); a killed one resumes from its last
stage file and, since every random stream is derived from ``seed`` through one
``numpy.random.SeedSequence`` and checkpoints carry their RNG state, ends with the score an
uninterrupted run would have had. A file that fails its digest is redone, and so is every
stage after it. torch and the BLAS libraries run single-threaded (threadpoolctl), so seeds can
run side by side in processes and a score does not depend on how many there are.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vpopt.objective import stages
from vpopt.objective.base import Objective, RunSpec
from vpopt.objective.budget import Budget
from vpopt.objective.cache import admitted, finished_run, run_key, save_json
from vpopt.objective.data import split_rollouts
from vpopt.objective.progress import Bars
from vpopt.objective.references import normalise, references
from vpopt.objective.result import RunResult, keyed_versions, package_versions, top_quartile_mean
from vpopt.objective.stages import STAGES
from vpopt.objective.vae_attempts import attempt_seed as _attempt_seed  # noqa: F401
from vpopt.objective.vae_attempts import int_seed, train_vae_attempts
from vpopt.scene.config import SceneConfig
from vpopt.scene.task import episode_targets
from vpopt.scene.viewpoint import Viewpoint
from vpopt.worldmodel.compute import resolved
from vpopt.worldmodel.mdrnn import MDRNN
from vpopt.worldmodel.vae import VAE

_STREAMS = ("data", "split", "vae", "mdrnn", "cma")
#: packages whose versions decide a result: part of every run's cache key, so upgrading
#: torch or cma never reuses a run computed with the old one
_KEYED_PACKAGES = ("torch", "pybullet", "cma", "numpy", "scipy", "scikit-learn")


#: The world-model objective's declared version, the ``code`` of every run key. It is
#: the value the retired source hash had when the committed runs were computed, so they
#: keep their keys. Bump it (to "2", "3", ...) in the same commit as any change that
#: moves a number of an unchanged run; the golden tests fail until you do.
VERSION = "3dbae139608e"


def run_payload(viewpoint: Viewpoint, seed: int, budget: Budget, scene: SceneConfig,
                compute: dict[str, str] | None = None) -> dict:
    """What decides a run's result: its cache key is the digest of this. ``compute``
    defaults to what the budget's device and precision resolve to here."""
    compute = compute or resolved(budget.device, budget.precision)
    return {"viewpoint": viewpoint.to_dict(), "seed": int(seed), "budget": budget.to_dict(),
            "scene": scene.result_dict(), "code": VERSION, "compute": compute,
            "packages": keyed_versions(_KEYED_PACKAGES, compute)}


def run_dir_for(viewpoint: Viewpoint, seed: int, budget: Budget, scene: SceneConfig,
                runs_dir: Path) -> Path:
    return Path(runs_dir) / run_key(run_payload(viewpoint, seed, budget, scene))


def streams(seed: int) -> dict[str, np.random.SeedSequence]:
    """A run's independent random streams (``data``, ``split``, ``vae``, ``mdrnn``,
    ``cma``, ...), spawned from ``seed``: each stage owns one, so a stage's randomness
    never depends on how much an earlier stage drew. ``ValueError`` for a bad seed."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return dict(zip(_STREAMS, np.random.SeedSequence(int(seed)).spawn(len(_STREAMS)), strict=True))


#: first spawn key of a variant stream: above any VAE retry's key (``_attempt_seed``)
_VARIANT_KEY = 1000
#: the parts of a world model that ``variant_streams`` can draw from another stream
VARIANT_PARTS = ("vae", "mdrnn")


def variant_streams(seed: int, **variant: int) -> dict[str, np.random.SeedSequence]:
    """``streams(seed)`` with the stream of each part in ``variant`` (``vae``, ``mdrnn``)
    at a nonzero value ``k`` replaced by its child keyed ``(1000 + k,)``: the same rollouts
    (and VAE) with another VAE (or MDN-RNN) initialisation and minibatch order. Every value
    at 0 is ``streams(seed)`` itself."""
    ss = streams(seed)
    for part, k in variant.items():
        if part not in VARIANT_PARTS:
            raise ValueError(f"unknown world-model part {part!r}; allowed: "
                             f"{', '.join(VARIANT_PARTS)}")
        if isinstance(k, bool) or not isinstance(k, int) or k < 0:
            raise ValueError(f"variant {part} must be a non-negative integer, got {k!r}")
        if k:
            base = ss[part]
            ss[part] = np.random.SeedSequence(base.entropy,
                                              spawn_key=(*base.spawn_key, _VARIANT_KEY + k))
    return ss


class WorldModelObjective(Objective):
    """The paper's pipeline as an :class:`~vpopt.objective.base.Objective`."""

    name = "vpopt.objective:evaluate"
    version = VERSION

    def finished(self, spec: RunSpec, viewpoint: Viewpoint, seed: int) -> RunResult | None:
        found = finished_run(Path(spec.runs_dir),
                             lambda compute: run_payload(viewpoint, seed, spec.budget,
                                                         spec.scene, compute),
                             admitted(spec.budget.device, spec.budget.precision))
        if found is None:
            return None
        result = RunResult.from_dict(found[1])
        result.cached = True
        return result

    def evaluate(self, spec: RunSpec, viewpoint: Viewpoint, seed: int, *,
                 progress: bool = False) -> RunResult:
        """Score one viewpoint for one seed at one budget (the paper's Table III score).

        torch and the BLAS under numpy and pycma run on one thread here whatever the
        caller's process looks like (threadpoolctl), so a score never depends on
        ``n_jobs``: measured before the pin, the same run gave scores differing in the 8th
        digit with 1 and 2 OpenBLAS threads.
        """
        import torch
        from threadpoolctl import threadpool_limits

        streams(seed)  # a bad seed fails before any lookup
        done = self.finished(spec, viewpoint, seed)
        if done is not None:
            return done
        torch.set_num_threads(1)
        budget, scene, runs_dir = spec.budget, spec.scene, Path(spec.runs_dir)
        payload = run_payload(viewpoint, seed, budget, scene)
        key = run_key(payload)
        run_dir = runs_dir / key
        run_dir.mkdir(parents=True, exist_ok=True)
        save_json(run_dir / "run.json", payload)
        with threadpool_limits(limits=1):
            result = _compute(viewpoint, seed, budget, scene, runs_dir, run_dir, payload,
                              progress)
        result.cache_key = key
        save_json(run_dir / "result.json", result.to_dict())
        return result


WORLD_MODEL = WorldModelObjective()
#: ``vpopt.objective:evaluate``, the name study and grid files use
evaluate = WORLD_MODEL


@dataclass
class WorldModel:
    """A run's world-model stages, cached in its run directory (see the module doc).

    ``vae`` is ``None`` when every VAE attempt collapsed; then ``latents``, ``probe`` and
    ``mdrnn`` are ``None`` too. ``collapses`` and ``misses`` are the failed VAE attempts
    (``vpopt.objective.vae_attempts``). Layout of ``data``: ``vpopt.objective.data``;
    ``latents`` is ``(R, T, 32)``.
    """

    data: dict
    data_seconds: float
    train_idx: np.ndarray
    held_idx: np.ndarray
    vae: VAE | None
    vae_meta: dict
    collapses: list
    latents: np.ndarray | None = None
    probe: dict | None = None
    mdrnn: MDRNN | None = None
    mdrnn_meta: dict = field(default_factory=dict)
    misses: list = field(default_factory=list)

    def retries(self, budget: Budget) -> dict:
        """The failed VAE attempts as a result records them: ``vae_collapses`` always,
        ``vae_probe_misses`` where the budget's probe can miss (a result of a budget
        whose ``probe_min_accuracy`` is 0 keeps the bytes it had before the rule)."""
        out: dict = {"vae_collapses": self.collapses}
        if budget.probe_min_accuracy > 0:
            out["vae_probe_misses"] = self.misses
        return out


def world_model(viewpoint: Viewpoint, seed: int, budget: Budget, scene: SceneConfig,
                run_dir: Path, bars: Bars, *, with_mdrnn: bool = True,
                ss: dict[str, np.random.SeedSequence] | None = None) -> WorldModel:
    """Rollouts, their split, the VAE (the recorded retry rule), its latents and probe, and
    the MDN-RNN of one run: every stage before the controller, each from the seed's own
    stream. The cheaper fidelities reuse it (the latent probe stops before the MDN-RNN,
    ``with_mdrnn=False``: the stages before it do not depend on it); so do the
    benchmarks. ``ss`` replaces ``streams(seed)`` (the noise-split design,
    ``vpopt.objective.noise_split``, gives a part of the world model another stream)."""
    ss = streams(seed) if ss is None else ss
    data, t_data = stages.data_stage(run_dir, viewpoint, scene, budget, ss["data"], bars)
    train_idx, held_idx = split_rollouts(data["corners"], budget.heldout_fraction,
                                         np.random.default_rng(ss["split"]))
    tried = train_vae_attempts(run_dir, data, train_idx, held_idx, budget, ss["vae"], bars)
    wm = WorldModel(data, t_data, train_idx, held_idx, tried.vae, tried.meta, tried.collapses,
                    tried.latents, tried.probe, misses=tried.misses)
    if tried.vae is None or not with_mdrnn:
        return wm
    wm.mdrnn, wm.mdrnn_meta = stages.mdrnn_stage(run_dir, wm.latents, data, train_idx,
                                                 held_idx, budget, int_seed(ss["mdrnn"]),
                                                 bars)
    return wm


def _compute(viewpoint: Viewpoint, seed: int, budget: Budget, scene: SceneConfig,
             runs_dir: Path, run_dir: Path, payload: dict, progress: bool) -> RunResult:
    bars = Bars(enabled=progress, label=f"{viewpoint.label()} seed={seed} [{budget.name}]")
    wm = world_model(viewpoint, seed, budget, scene, run_dir, bars)
    refs = references(scene, budget, runs_dir, VERSION)
    common = {"viewpoint": viewpoint.to_dict(), "seed": int(seed), "budget": budget.to_dict(),
              "scene": scene.to_dict(), "versions": package_versions(), "references": refs,
              "run_dir": str(run_dir), "compute": payload["compute"]}
    if wm.vae is None:  # every attempt collapsed: the agent sees nothing, it is image-blind
        return RunResult(score=refs["blind"], curve=[], normalised_score=0.0,
                         status="collapsed", timings={"data": wm.data_seconds},
                         controller=wm.retries(budget), **common)
    state, work = stages.controller_stage(run_dir, viewpoint, scene, wm.vae, wm.mdrnn, budget,
                                          streams(seed)["cma"], bars, wm.latents, wm.data,
                                          episode_targets(scene, seed))
    score = top_quartile_mean([r for _, r in state.curve])
    return RunResult(
        score=score, curve=list(state.curve), probe=wm.probe,
        timings={"data": wm.data_seconds, "vae": wm.vae_meta["seconds"],
                 "mdrnn": wm.mdrnn_meta["seconds"], "controller": work["seconds"]},
        normalised_score=normalise(score, refs),
        checkpoints={name: str(run_dir / name) for name in STAGES[:4]},
        controller=controller_record(budget, state, work, wm.retries(budget)), **common,
    )


def controller_record(budget: Budget, state: object, work: dict, retries: dict) -> dict:
    """How the controller was trained: mode, dream checks, work done, VAE retries
    (``WorldModel.retries``)."""
    record = {"training": budget.controller_training, **retries,
              "frames": int(work["frames"]), "agent_steps": int(work["agent_steps"]),
              "generations_run": int(work["generations_run"])}
    record["frames_per_s"] = work["frames"] / max(work["scene_seconds"], 1e-9)
    if work["agent_steps"]:
        record["agent_steps_per_s"] = work["agent_steps"] / max(work["dream_seconds"], 1e-9)
    init = getattr(state, "extra", {}).get("init")
    record["init"] = {"kind": budget.controller_init, **(init or {})}
    dream = getattr(state, "extra", {}).get("dream")
    if dream is not None:
        record["dream_checks"] = [[int(g), None if rho != rho else float(rho)]
                                  for g, rho in dream["checks"]]
        record["dream_switched_at"] = dream["switched_at"]
    return record
