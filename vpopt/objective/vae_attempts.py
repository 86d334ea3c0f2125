"""The recorded rule for a VAE that failed: which attempts a run trains, and which it keeps.

A VAE attempt fails in one of two ways:

- **collapse**: its decoder is dead (``VAECollapseError``, checked when the budget's
  ``check_collapse`` is on);
- **missed target**: its latent means do not say where the target is, the held-out
  accuracy of the latent probe (``vpopt.worldmodel.probe``: which of the target's corners)
  below the budget's ``probe_min_accuracy``. At 0, every preset's value but
  ``decision``'s, no attempt can miss, and a run trains exactly what it trained before
  this rule existed. With ``probe_reference = "pixels"`` (``decision``) the threshold is
  relative to what the view shows: an attempt misses only when its accuracy is also below
  ``probe_min_accuracy`` times the pixel probe's on the same frames (``reads_target``),
  so a camera whose obstacle hides the target is not retrained for what it cannot show.

In a region scene the miss check reads ``target_r2`` (where the target is) in place of
the corner accuracy (``cue``), against the pixels' ``target_r2`` on the same frames.

The budget's ``vae_miss_rule`` says what a miss costs. ``retry`` (``decision``): what
follows. ``record`` (``perception``): a miss is recorded, with the pixels' reading, and
the attempt is kept; only a collapse (a fault) is retrained. A VAE that cannot learn what
its view shows is then the measurement, paid for once, not a fault retried until a lucky
seed passes.

A failed attempt is retrained from the next derived seed (attempt ``k > 0``: the VAE
stream's child keyed ``(k,)``, ``attempt_seed``), at most ``budget.vae_attempts``
trainings in all, and every failure is recorded with its seconds (a retry is part of
the run's cost, and counted: ``collapses`` and ``misses`` below). The run keeps:

1. the first attempt that passes both checks;
2. else, if some attempt missed the target without collapsing, the latest such attempt
   (a viewpoint that hides the target every time is a poor viewpoint, and its controller
   trains on what the camera does show); if that attempt is not the last one trained,
   it is retrained from its own seed, which gives the same weights;
3. else (every attempt collapsed) none: the run is image-blind, status "collapsed".

Resume: a retry's checkpoint carries its attempt and the failures before it in its meta
(``"attempts"``), so a run killed after a retry resumes with its whole record; a missed
attempt's checkpoint is removed before the next attempt trains, so a later attempt's
weights are never read as an earlier one's. Attempt 0's checkpoint carries no record:
its bytes are what they were before the rule.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vpopt.objective import stages
from vpopt.objective.budget import Budget
from vpopt.objective.progress import Bars
from vpopt.worldmodel.train_vae import VAECollapseError
from vpopt.worldmodel.vae import VAE


def int_seed(ss: np.random.SeedSequence) -> int:
    """A 32-bit integer seed drawn from ``ss`` (for torch and other integer-seeded code)."""
    return int(ss.generate_state(1, np.uint32)[0])


def attempt_seed(ss: np.random.SeedSequence, attempt: int) -> int:
    """Attempt 0 uses ``ss`` itself; a retry ``k`` a child keyed ``(k,)``: all derived."""
    if attempt == 0:
        return int_seed(ss)
    child = np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, attempt))
    return int_seed(child)


@dataclass
class VAEAttempts:
    """What the rule kept: ``vae`` (``None`` when every attempt collapsed), its training
    ``meta``, its ``latents`` ``(R, T, 32)`` and ``probe``; ``collapses`` and ``misses``
    are the failed attempts' records, ``kept`` the attempt the run uses (``None``: none)."""

    vae: VAE | None
    meta: dict
    latents: np.ndarray | None
    probe: dict | None
    collapses: list[dict] = field(default_factory=list)
    misses: list[dict] = field(default_factory=list)
    kept: int | None = None


def _record(collapses: list[dict], misses: list[dict], kept: bool = False) -> dict:
    return {"collapses": list(collapses), "misses": list(misses), "kept": kept}


def train_vae_attempts(run_dir: Path, data: dict, train_idx: np.ndarray,
                       held_idx: np.ndarray, budget: Budget, ss: np.random.SeedSequence,
                       bars: Bars) -> VAEAttempts:
    """Apply the rule (module doc) to one run's VAE; stages cached in ``run_dir``."""
    prior = stages.vae_attempts_record(run_dir)
    collapses = list(prior.get("collapses", []))
    misses = list(prior.get("misses", []))
    attempt = prior.get("attempt", 0)
    pixels: dict = {}  # the frames' pixel reading, once a run (reads_target)
    while attempt < budget.vae_attempts:
        record = _record(collapses, misses, prior.get("kept", False)) if attempt else None
        start = time.perf_counter()
        try:
            vae, meta = stages.vae_stage(run_dir, data, train_idx, held_idx, budget,
                                         attempt_seed(ss, attempt), bars,
                                         attempts=record and {"attempt": attempt, **record})
        except VAECollapseError as err:  # its seconds count: a retry is part of the run's cost
            collapses.append({"attempt": attempt, "seconds": time.perf_counter() - start,
                              **{k: float(v) for k, v in err.stats.items()}})
            attempt += 1
            continue
        z = stages.latents(vae, data["frames"], budget)
        probe = stages.probe(z, data, train_idx, held_idx)
        found = reads_target(probe, data, train_idx, held_idx, budget, pixels)
        if found or prior.get("kept") or attempt == budget.vae_attempts - 1 \
                or budget.vae_miss_rule == "record":
            if not found and not prior.get("kept"):
                misses.append(_miss(attempt, meta, probe))
            return VAEAttempts(vae, meta, z, probe, collapses, misses, attempt)
        misses.append(_miss(attempt, meta, probe))
        stages.invalidate_from(run_dir, "vae.ckpt")
        prior = {}
        attempt += 1
    return _keep_latest_miss(run_dir, data, train_idx, held_idx, budget, ss, bars,
                             collapses, misses)


def reads_target(probe: dict, data: dict, train_idx: np.ndarray, held_idx: np.ndarray,
                 budget: Budget, memo: dict | None = None) -> bool:
    """Does the attempt pass the miss check? ``probe_reference = "pixels"``: an accuracy
    below ``probe_min_accuracy`` still passes when it is at least ``probe_min_accuracy``
    times what the frames' pixels read (``stages.pixel_probe``, written into ``probe`` as
    ``pixel_corner_accuracy``). The pixel probe runs only below the threshold, so an
    attempt that passes outright trains and records exactly what it did without it;
    ``memo`` keeps its reading for the run's later attempts (the same frames)."""
    key = cue(probe)
    verdict = probe_verdict(probe[key], budget)
    if verdict is not None:
        return verdict
    memo = {} if memo is None else memo
    if "pixels" not in memo:
        memo["pixels"] = stages.pixel_probe(data, train_idx, held_idx)[key]
    shown = probe[f"pixel_{key}"] = memo["pixels"]
    return bool(probe_verdict(probe[key], budget, shown))


def cue(probe: dict) -> str:
    """The probe statistic the miss check reads: ``corner_accuracy`` (which named target
    is lit), or in a region scene ``target_r2`` (where the target is: held-out R^2 of its
    centre, 1 = read exactly, 0 = no better than the region's mean)."""
    return "target_r2" if "target_r2" in probe else "corner_accuracy"


def probe_verdict(accuracy: float, budget: Budget, pixels: float | None = None
                  ) -> bool | None:
    """The miss check's verdict on an attempt of this target accuracy: passes at or above
    ``probe_min_accuracy``; below it, misses under ``probe_reference = "none"``, else
    passes when at least ``probe_min_accuracy`` × the frames' pixel accuracy ``pixels``
    (``None``: the pixels are needed and not read). ``reads_target`` and the world-noise
    cells' derivation (``benchmarks/bench_world_noise.same_attempts``) both apply it."""
    if accuracy >= budget.probe_min_accuracy:
        return True
    if budget.probe_reference == "none":
        return False
    return None if pixels is None else accuracy >= budget.probe_min_accuracy * pixels


def _miss(attempt: int, meta: dict, probe: dict) -> dict:
    key = cue(probe)
    shown = {f"pixel_{key}": float(probe[f"pixel_{key}"])} if f"pixel_{key}" in probe else {}
    chance = {"chance": float(probe["chance"])} if key == "corner_accuracy" else {}
    return {"attempt": attempt, "seconds": float(meta["seconds"]), key: float(probe[key]),
            **chance, **shown}


def _keep_latest_miss(run_dir: Path, data: dict, train_idx: np.ndarray,
                      held_idx: np.ndarray, budget: Budget, ss: np.random.SeedSequence,
                      bars: Bars, collapses: list[dict], misses: list[dict]) -> VAEAttempts:
    """Every attempt failed: rule 2 (the latest missed attempt, retrained) or rule 3."""
    if not misses:
        return VAEAttempts(None, {}, None, None, collapses, misses, None)
    attempt = misses[-1]["attempt"]
    vae, meta = stages.vae_stage(run_dir, data, train_idx, held_idx, budget,
                                 attempt_seed(ss, attempt), bars,
                                 attempts={"attempt": attempt,
                                           **_record(collapses, misses, kept=True)})
    z = stages.latents(vae, data["frames"], budget)
    return VAEAttempts(vae, meta, z, stages.probe(z, data, train_idx, held_idx), collapses,
                       misses, attempt)
