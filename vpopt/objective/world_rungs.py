"""The ladder's rungs that train the view's own world model: the latent probe and the
reward-model controller before CMA-ES.

Both run the pipeline's own stages (:mod:`vpopt.objective.stages`), in the order and with
the random streams of ``vpopt.objective.pipeline.world_model``, so for a ``(viewpoint, seed,
budget)`` they train exactly the world model the world-model objective trains:

1. ``data.npz``: ``budget.rollouts`` random rollouts rendered from the view;
2. the pipeline's rollout split (``split_rollouts``, stratified by target);
3. ``vae.ckpt``: the VAE, under the pipeline's retry rule for a collapsed VAE;
4. (reward model only) ``mdrnn.ckpt``: the MDN-RNN on the VAE's latent means.

The stage files live in a directory of their own, ``runs_dir/<key>``, the key hashing the
world-model objective's run payload (``pipeline.run_payload``: viewpoint, seed, budget,
scene, its version, compute, packages) plus ``{"ladder": STAGES_NAME, "ladder_version":
STAGES_VERSION}``, so the two rungs share one world model per run and never touch the
world-model objective's own run directories. Each rung's result is
``<dir>/<rung>.json``, stored with its own key (the payload plus the rung's name and
version): a rung whose version changed recomputes only its last step.

**Latent probe** (``score = -RMSE`` metres, higher is better): ``StandardScaler + Ridge``
(alpha 1) from the VAE's latent mean ``mu_t`` (32) to ``y_t = x_target - x_tip,t`` (3),
fitted on the training rollouts' frames and scored on the held-out rollouts'
(``-sqrt(mean_t ||y_hat_t - y_t||^2)``). **It uses simulator state** (``y``) as its
regression target, like the pixel probe, but reads it off the agent's own
representation: what the VAE *kept* of what the view shows. Linear, because the
controller is linear in ``mu`` (and the LSTM state). If every VAE attempt collapsed the
score is the image-blind RMSE (predicting the training mean), ``status = "collapsed"``.

**Reward-model controller** (reward units, the world-model score's scale): the MDN-RNN,
then the controller ``vpopt.objective.warmstart`` fits from the rollouts' observed
rewards (``stages.reward_model_start``: three gains, one real evaluation of the four
targets each, in the lockstep evaluator of the controller stage). The score is the chosen
start's mean episode total: the world-model objective's controller at generation 0 (its
``controller.init.totals`` record, ``max``). No simulator state enters it. A collapsed
VAE scores the image-blind reference, as in the pipeline.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from vpopt.objective import pipeline, stages
from vpopt.objective.base import RunSpec
from vpopt.objective.budget import Budget
from vpopt.objective.cache import admitted, load_json, run_key, save_json
from vpopt.objective.progress import Bars
from vpopt.objective.references import normalise, references
from vpopt.objective.result import RunResult, package_versions
from vpopt.scene.config import SceneConfig
from vpopt.scene.task import episode_targets
from vpopt.scene.viewpoint import Viewpoint

STAGES_NAME = "vpopt.objective.world_rungs:stages"
#: bump when what the shared stage directory holds changes
STAGES_VERSION = "1"
LATENT_RIDGE = 1.0


def stage_payload(viewpoint: Viewpoint, seed: int, budget: Budget, scene: SceneConfig,
                  compute: dict[str, str] | None = None,
                  variant: dict[str, int] | None = None) -> dict:
    """The shared stage directory's payload (see the module doc). A world model whose
    parts come from other streams (``noise_split.variant_streams``) adds its ``variant``;
    the plain one (every part from ``seed``) has none, so it keeps its directory."""
    payload = {**pipeline.run_payload(viewpoint, seed, budget, scene, compute),
               "ladder": STAGES_NAME, "ladder_version": STAGES_VERSION}
    if variant and any(variant.values()):
        payload["variant"] = dict(sorted(variant.items()))
    return payload


def rung_key(payload: dict, name: str, version: str) -> str:
    return run_key({**payload, "rung": name, "rung_version": version})


def finished(spec: RunSpec, viewpoint: Viewpoint, seed: int, budget: Budget, short: str,
             name: str, version: str, variant: dict[str, int] | None = None
             ) -> RunResult | None:
    """The stored result under any resolution the budget admits (the pipeline's rule)."""
    for compute in admitted(budget.device, budget.precision):
        payload = stage_payload(viewpoint, seed, budget, spec.scene, compute, variant)
        folder = Path(spec.runs_dir) / run_key(payload)
        stored = load_json(folder / f"{short}.json")
        if stored is not None and stored.get("cache_key") == rung_key(payload, name, version):
            result = RunResult.from_dict(stored)
            result.cached = True
            return result
    return None


def world_model(run_dir: Path, viewpoint: Viewpoint, seed: int, budget: Budget,
                scene: SceneConfig, with_mdrnn: bool, bars: Bars,
                variant: dict[str, int] | None = None) -> pipeline.WorldModel:
    """The pipeline's own stages up to the VAE (and the MDN-RNN if ``with_mdrnn``),
    cached in ``run_dir``: ``pipeline.world_model``, the function the world-model
    objective runs, so the rungs cannot drift from it; ``variant`` draws parts from
    ``pipeline.variant_streams``."""
    ss = pipeline.variant_streams(seed, **variant) if variant else None
    return pipeline.world_model(viewpoint, seed, budget, scene, run_dir, bars,
                                with_mdrnn=with_mdrnn, ss=ss)


def stage_seconds(wm: pipeline.WorldModel) -> dict[str, float]:
    """The world model's stage seconds (a VAE that collapsed every time: its attempts')."""
    out = {"data": wm.data_seconds,
           "vae": wm.vae_meta.get("seconds", sum(c["seconds"] for c in wm.collapses + wm.misses))}
    if wm.mdrnn is not None:
        out["mdrnn"] = wm.mdrnn_meta["seconds"]
    return out


def latent_regression(z: np.ndarray, data: dict, train_idx: np.ndarray,
                      held_idx: np.ndarray) -> dict[str, float]:
    """Ridge from latents ``z (R, T, L)`` to ``target - tip`` ``(R, T, 3)``, trained on
    ``train_idx``'s rollouts, scored on ``held_idx``'s: ``{"rmse", "r2", "blind_rmse"}``
    (metres). ``z = None`` gives the image-blind RMSE for both."""
    from sklearn.linear_model import Ridge
    from sklearn.metrics import r2_score
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    y = (data["targets"][:, None, :] - data["tips"]).astype(np.float64)
    y_tr, y_ho = y[train_idx].reshape(-1, 3), y[held_idx].reshape(-1, 3)
    blind = float(np.sqrt(np.mean(np.sum((y_ho - y_tr.mean(axis=0)) ** 2, axis=1))))
    if z is None:
        return {"rmse": blind, "r2": 0.0, "blind_rmse": blind}
    width = z.shape[-1]
    model = make_pipeline(StandardScaler(), Ridge(alpha=LATENT_RIDGE))
    model.fit(z[train_idx].reshape(-1, width).astype(np.float64), y_tr)
    pred = model.predict(z[held_idx].reshape(-1, width).astype(np.float64))
    return {"rmse": float(np.sqrt(np.mean(np.sum((pred - y_ho) ** 2, axis=1)))),
            "r2": float(r2_score(y_ho, pred, multioutput="variance_weighted")),
            "blind_rmse": blind}


def _common(viewpoint: Viewpoint, seed: int, budget: Budget, scene: SceneConfig,
            run_dir: Path, payload: dict, name: str) -> dict:
    return {"viewpoint": viewpoint.to_dict(), "seed": int(seed), "budget": budget.to_dict(),
            "scene": scene.to_dict(), "versions": package_versions(),
            "run_dir": str(run_dir), "compute": payload["compute"], "objective": name}


def latent_probe_result(wm: pipeline.WorldModel, common: dict, budget: Budget) -> RunResult:
    """The latent probe's ``RunResult`` from a trained world model (see the module doc);
    ``probe`` also holds the pipeline's own probe (target corner accuracy, tip R^2)."""
    start = time.perf_counter()
    reg = latent_regression(wm.latents, wm.data, wm.train_idx, wm.held_idx)
    status, probe = ("collapsed", {}) if wm.vae is None else ("ok", wm.probe)
    refs = {"blind": -reg["blind_rmse"], "oracle": 0.0}
    return RunResult(score=-reg["rmse"], curve=[], references=refs,
                     normalised_score=normalise(-reg["rmse"], refs), status=status,
                     probe={**probe, **reg}, controller=wm.retries(budget),
                     timings={**stage_seconds(wm), "probe": time.perf_counter() - start},
                     **common)


def reward_model_result(wm: pipeline.WorldModel, common: dict, viewpoint: Viewpoint, budget: Budget,
                        scene: SceneConfig, runs_dir: Path) -> RunResult:
    """The reward-model controller's ``RunResult`` (see the module doc)."""
    from vpopt.objective.lockstep import evaluator_pair

    refs = references(scene, budget, runs_dir, pipeline.VERSION)
    record: dict = {"kind": "reward_model", **wm.retries(budget)}
    if wm.vae is None:
        return RunResult(score=refs["blind"], curve=[], references=refs, normalised_score=0.0,
                         status="collapsed", controller=record, timings=stage_seconds(wm),
                         **common)
    start = time.perf_counter()
    with evaluator_pair(viewpoint, scene, wm.vae, wm.mdrnn.cell(),
                        episode_targets(scene, common["seed"]), budget.popsize,
                        device=budget.device, precision=budget.precision) as (ev, held):
        x0, init = stages.reward_model_start(wm.mdrnn, wm.latents, wm.data, scene,
                                             budget, ev.evaluate)
        score = float(max(init["totals"]))
        if held is not ev:  # a region scene: the chosen start on the held-out targets
            score = float(held.evaluate(np.asarray(x0)[None]).mean())
        frames = ev.frames_run + (held.frames_run if held is not ev else 0)
    record.update(init=init, frames=int(frames))
    return RunResult(score=score, curve=[(0, score)], references=refs,
                     normalised_score=normalise(score, refs), controller=record,
                     timings={**stage_seconds(wm), "start": time.perf_counter() - start},
                     **common)


def evaluate(spec: RunSpec, viewpoint: Viewpoint, seed: int, budget: Budget, short: str,
             name: str, version: str, progress: bool = False,
             variant: dict[str, int] | None = None) -> RunResult:
    """Run the rung ``short`` (``"latent_probe"`` or ``"reward_model"``) for one view and
    seed at ``budget``, cached (see the module doc); ``variant``: the world model of
    ``pipeline.variant_streams(seed, **variant)``, in a directory of its own."""
    import torch
    from threadpoolctl import threadpool_limits

    if short not in ("latent_probe", "reward_model"):
        raise ValueError(f"unknown world-model rung {short!r}; allowed: latent_probe, "
                         "reward_model")
    pipeline.variant_streams(seed, **(variant or {}))  # bad input fails before any lookup
    done = finished(spec, viewpoint, seed, budget, short, name, version, variant)
    if done is not None:
        return done
    torch.set_num_threads(1)
    payload = stage_payload(viewpoint, seed, budget, spec.scene, variant=variant)
    run_dir = Path(spec.runs_dir) / run_key(payload)
    run_dir.mkdir(parents=True, exist_ok=True)
    save_json(run_dir / "run.json", payload)
    if variant and any(variant.values()):
        reuse_shared_stages(run_dir, stage_payload(viewpoint, seed, budget, spec.scene),
                            Path(spec.runs_dir), variant)
    bars = Bars(enabled=progress, label=f"{viewpoint.label()} seed={seed} [{short}]")
    common = _common(viewpoint, seed, budget, spec.scene, run_dir, payload, name)
    with threadpool_limits(limits=1):
        wm = world_model(run_dir, viewpoint, seed, budget, spec.scene,
                         short == "reward_model", bars, variant)
        if short == "latent_probe":
            result = latent_probe_result(wm, common, budget)
        else:
            result = reward_model_result(wm, common, viewpoint, budget, spec.scene,
                                         Path(spec.runs_dir))
    result.cache_key = rung_key(payload, name, version)
    save_json(run_dir / f"{short}.json", result.to_dict())
    return result


def reuse_shared_stages(run_dir: Path, plain_payload: dict, runs_dir: Path,
                        variant: dict[str, int]) -> None:
    """Link the plain world model's stage files that a variant shares into its directory:
    the rollouts always (``data`` and ``split`` keep their streams), the VAE when only the
    MDN-RNN varies. They are what the variant would compute, bit for bit (same streams,
    same compute: the payload holds it); a missing or unverifiable file is recomputed by
    its stage as usual."""
    plain = runs_dir / run_key(plain_payload)
    shared = ["data.npz"] + ([] if variant.get("vae") else ["vae.ckpt"])
    for name in shared:
        source, target = plain / name, run_dir / name
        if source.exists() and not target.exists():
            target.hardlink_to(source)


def controller_stream(seed: int, controller: int) -> np.random.SeedSequence:
    """The CMA-ES stream of controller seed ``controller`` on ``seed``'s world model:
    the pipeline's own for 0 (so 0 reproduces the world-model objective's run), else a
    child of it keyed ``(controller,)``."""
    ss = pipeline.streams(seed)["cma"]
    if controller == 0:
        return ss
    return np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, int(controller)))


def curve_record(state) -> dict:
    """A CMA-ES state's logged curve and reward-model start, as plain JSON."""
    init = state.extra.get("init") or {}
    totals = init.get("totals")
    return {"curve": [[int(g), float(r)] for g, r in state.curve],
            "start": float(max(totals)) if totals else None}


def nested_run(spec: RunSpec, viewpoint: Viewpoint, seed: int, controller: int,
               budget: Budget, progress: bool = False) -> dict:
    """One cell of the nested design (views x world-model seeds x controller seeds): the
    world model of ``(viewpoint, seed)`` from the shared stage directory, then CMA-ES from
    :func:`controller_stream`, cached in ``<dir>/controller-<c>/``. Returns ``{"score",
    "status", "seconds", "run_dir", "compute", "curve", "start"}`` (``curve`` the
    logged ``(generation, reward)`` rows, ``start`` the reward-model start's best total,
    so any shorter budget's score can be read off); controller 0 scores what ``standard``
    scores."""
    import torch
    from threadpoolctl import threadpool_limits

    from vpopt.objective.result import top_quartile_mean

    payload = stage_payload(viewpoint, seed, budget, spec.scene)
    run_dir = Path(spec.runs_dir) / run_key(payload)
    out_dir = run_dir / f"controller-{int(controller)}"
    stored = load_json(out_dir / "result.json")
    if stored is not None:
        return stored
    out_dir.mkdir(parents=True, exist_ok=True)
    save_json(run_dir / "run.json", payload)
    torch.set_num_threads(1)
    bars = Bars(enabled=progress, label=f"{viewpoint.label()} seed={seed} c={controller}")
    start = time.perf_counter()
    with threadpool_limits(limits=1):
        wm = world_model(run_dir, viewpoint, seed, budget, spec.scene, True, bars)
        if wm.vae is None:
            score, status = references(spec.scene, budget, Path(spec.runs_dir),
                                       pipeline.VERSION)["blind"], "collapsed"
        else:
            state, _ = stages.controller_stage(
                out_dir, viewpoint, spec.scene, wm.vae, wm.mdrnn, budget,
                controller_stream(seed, controller), bars, wm.latents, wm.data,
                episode_targets(spec.scene, seed))
            score, status = top_quartile_mean([r for _, r in state.curve]), "ok"
    record = {"score": float(score), "status": status, "run_dir": str(out_dir),
              "seconds": time.perf_counter() - start, "compute": payload["compute"]}
    if wm.vae is not None:
        record.update(curve_record(state))
    save_json(out_dir / "result.json", record)
    return record
