"""Synthetic objectives with a known optimum, for tests and the search benchmark.

Each ``evaluate``-style function here has exactly the signature of the real objective,
``f(viewpoint, seed, budget, runs_dir, scene=None) -> RunResult``, and returns a real
:class:`~vpopt.objective.result.RunResult`: a noisy learning curve of ``budget.n_logged``
logged rewards (capped at 2,000) whose score is its ``top_quartile_mean``, as in the
paper. Everything is seeded by ``(landscape, viewpoint, seed)``, so a run is
reproducible and two viewpoints evaluated with the same seed share the seed's "luck"
(a per-seed offset, like a good or bad initialisation), which makes paired comparisons
meaningful.

Caching mimics the real objective: a finished run is written to
``runs_dir/synthetic/<cache_key>.json`` and a re-call returns it with ``cached=True``;
every real computation appends a line to ``runs_dir/synthetic/calls.log`` (and
``started.log`` when it starts), so a test can prove nothing completed was recomputed.

Noise: a run's asymptotic reward is the landscape's value plus a per-seed offset shared
by every viewpoint (``SHARED_SD``: the seed's luck, which a paired comparison removes),
plus a viewpoint-by-seed term (``RUN_SD``); the logged rewards add ``CURVE_SD``.

Landscapes (``LANDSCAPES``; the expected score is an increasing function of
:meth:`Landscape.expected`, so argmax and regret are those of ``expected``):

- ``wrapped_peak``: optimum at pan 350, tilt 38 (width 20 degrees), so its basin
  straddles the pan wrap at 0/360; a low second hill (0.3 of its height) at pan 150,
  tilt 30. The nearest paper viewpoints (a, d) are 10-12 degrees away.
- ``narrow_peak``: a narrow optimum (width 9 degrees) at pan 210, tilt 45 beside a broad,
  lower hill around pan 60, tilt 25, which is what the paper's grid sees.
- ``narrow_low``: a narrower optimum (width 7 degrees) low on the sphere at pan 292,
  tilt 20, far from the paper's grid, beside a broad lower hill on the grid (pan 40,
  tilt 42).
- ``twin_peaks``: two equal optima (width 12 degrees) at pan 100, tilt 25 and pan 255,
  tilt 60, on a flat floor; either peak is the answer.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vpopt.atomic import write_text_atomic
from vpopt.objective.budget import Budget
from vpopt.objective.result import RunResult, package_versions, top_quartile_mean
from vpopt.scene.config import SceneConfig
from vpopt.scene.viewpoint import Viewpoint

#: Score scale of the paper's Table III: about -3 (good) to -5 (bad), worse early on.
BASE, HEIGHT, START = -5.0, 2.0, -7.0
SHARED_SD, RUN_SD, CURVE_SD = 0.2, 0.35, 0.2


@dataclass(frozen=True)
class Landscape:
    """A sum of Gaussian bumps on the sphere: ``(theta, phi, width_deg, height)``."""

    name: str
    bumps: tuple[tuple[float, float, float, float], ...]

    @property
    def optimum(self) -> Viewpoint:
        theta, phi, _, _ = max(self.bumps, key=lambda b: b[3])
        return Viewpoint(theta, phi)

    @property
    def optima(self) -> list[Viewpoint]:
        """Every highest bump's centre (two for ``twin_peaks``)."""
        top = max(b[3] for b in self.bumps)
        return [Viewpoint(b[0], b[1]) for b in self.bumps if b[3] == top]

    def expected(self, theta: np.ndarray | float, phi: np.ndarray | float) -> np.ndarray:
        """Noise-free asymptotic reward at pan/tilt (degrees), broadcasting."""
        t, f = np.radians(np.asarray(theta, float)), np.radians(np.asarray(phi, float))
        u = np.stack([np.cos(f) * np.cos(t), np.cos(f) * np.sin(t), np.sin(f)], axis=-1)
        total = np.zeros(np.broadcast(t, f).shape)
        for bt, bf, width, height in self.bumps:
            c = Viewpoint(bt, bf).unit_vector()
            d = np.degrees(np.arccos(np.clip(u @ c, -1.0, 1.0)))
            total = total + height * np.exp(-0.5 * (d / width) ** 2)
        return BASE + HEIGHT * total

    def noisy_score(self, theta: float, phi: float, seed: int, n_logged: int = 40,
                    every: int = 1) -> tuple[float, list[tuple[int, float]]]:
        """One run's score and curve: deterministic in ``(name, theta, phi, seed)``."""
        rng = np.random.default_rng(_entropy(self.name, theta, phi, seed))
        seed_rng = np.random.default_rng([zlib.crc32(self.name.encode()), int(seed)])
        asymptote = (float(self.expected(theta, phi)) + seed_rng.normal(0.0, SHARED_SD)
                     + rng.normal(0.0, RUN_SD))
        n = max(1, min(int(n_logged), 2000))
        progress = 1.0 - np.exp(-4.0 * np.arange(1, n + 1) / n)
        rewards = START + (asymptote - START) * progress + rng.normal(0.0, CURVE_SD, n)
        gens = range(every, every * n + 1, every)
        curve = [(int(g), float(r)) for g, r in zip(gens, rewards, strict=True)]
        return top_quartile_mean(rewards), curve


LANDSCAPES: dict[str, Landscape] = {
    "wrapped_peak": Landscape("wrapped_peak", ((350.0, 38.0, 20.0, 1.0),
                                               (150.0, 30.0, 35.0, 0.3))),
    "narrow_peak": Landscape("narrow_peak", ((210.0, 45.0, 9.0, 1.0),
                                             (60.0, 25.0, 50.0, 0.55))),
    "narrow_low": Landscape("narrow_low", ((292.0, 20.0, 7.0, 1.0),
                                           (40.0, 42.0, 45.0, 0.55))),
    "twin_peaks": Landscape("twin_peaks", ((100.0, 25.0, 12.0, 1.0),
                                           (255.0, 60.0, 12.0, 1.0))),
}


def _entropy(name: str, theta: float, phi: float, seed: int) -> list[int]:
    return [zlib.crc32(name.encode()), int(round(theta * 1e6)) % 2**32,
            int(round(phi * 1e6)), int(seed)]


@functools.lru_cache(maxsize=1)
def _versions() -> dict[str, str]:
    return package_versions()


def _cache_key(name: str, viewpoint: Viewpoint, seed: int, budget: Budget,
               scene: SceneConfig | None) -> str:
    blob = json.dumps([name, viewpoint.to_dict(), int(seed), budget.to_dict(),
                       (scene or SceneConfig()).to_dict()], sort_keys=True)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


def _append(path: Path, line: str) -> None:
    # O_APPEND writes of one short line are atomic, so parallel workers cannot interleave.
    with open(path, "a", encoding="utf-8") as fh:
        fh.write(line + "\n")


def _evaluate(name: str, viewpoint: Viewpoint, seed: int, budget: Budget, runs_dir: Path,
              scene: SceneConfig | None, sleep: float = 0.0) -> RunResult:
    key = _cache_key(name, viewpoint, seed, budget, scene)
    folder = Path(runs_dir) / "synthetic"
    path = folder / f"{key}.json"
    if path.exists():
        result = RunResult.from_dict(json.loads(path.read_text()))
        result.cached = True
        return result
    folder.mkdir(parents=True, exist_ok=True)
    _append(folder / "started.log", f"{key} {viewpoint.theta} {viewpoint.phi} {seed} {os.getpid()}")
    t0 = time.perf_counter()
    if sleep > 0:
        time.sleep(sleep)
    score, curve = LANDSCAPES[name].noisy_score(viewpoint.theta, viewpoint.phi, seed,
                                                budget.n_logged, budget.eval_every)
    result = RunResult(
        viewpoint=viewpoint.to_dict(), seed=int(seed), budget=budget.to_dict(),
        scene=(scene or SceneConfig()).to_dict(), score=score, curve=curve,
        timings={"total": time.perf_counter() - t0}, versions=_versions(),
        run_dir=str(folder), cache_key=key, objective=f"{__name__}:{name}")
    write_text_atomic(path, result.to_json())
    _append(folder / "calls.log", f"{key} {viewpoint.theta} {viewpoint.phi} {seed} {os.getpid()}")
    return result


def wrapped_peak(viewpoint: Viewpoint, seed: int, budget: Budget, runs_dir: Path,
                 scene: SceneConfig | None = None) -> RunResult:
    """Optimum at pan 350, tilt 38: its basin crosses the pan wrap at 0/360."""
    return _evaluate("wrapped_peak", viewpoint, seed, budget, runs_dir, scene)


def narrow_peak(viewpoint: Viewpoint, seed: int, budget: Budget, runs_dir: Path,
                scene: SceneConfig | None = None) -> RunResult:
    """Narrow optimum at pan 210, tilt 45, next to a broad decoy hill."""
    return _evaluate("narrow_peak", viewpoint, seed, budget, runs_dir, scene)


def sleepy_wrapped_peak(viewpoint: Viewpoint, seed: int, budget: Budget, runs_dir: Path,
                        scene: SceneConfig | None = None) -> RunResult:
    """``wrapped_peak`` that first sleeps ``$VPOPT_SYNTHETIC_SLEEP`` seconds (default 0.5).

    For tests that kill a study mid-trial or run several workers side by side.
    """
    sleep = float(os.environ.get("VPOPT_SYNTHETIC_SLEEP", "0.5"))
    return _evaluate("wrapped_peak", viewpoint, seed, budget, runs_dir, scene, sleep)


def always_fails(viewpoint: Viewpoint, seed: int, budget: Budget, runs_dir: Path,
                 scene: SceneConfig | None = None) -> RunResult:
    """An objective that raises, for the failure-handling tests."""
    raise RuntimeError(f"synthetic failure at {viewpoint.label()} seed {seed}")


def simulate(landscape: Landscape, sampler: Any, n_trials: int, *,
             space: Any = None, seeds: tuple[int, ...] = (11, 12),
             checkpoints: tuple[int, ...] | None = None, warm_start: bool = False,
             evaluated_only: bool = False, recommend_seed: int = 0,
             trials_out: list[Any] | None = None) -> dict[int, Any]:
    """Run an in-memory Optuna study of ``landscape`` and recommend at ``checkpoints``.

    The trial value is the mean of ``noisy_score`` over ``seeds`` (a study's fixed seed
    list). Returns ``{n: Candidate}``: the posterior-mean recommendation
    (:func:`vpopt.search.gp.recommend`) after ``n`` complete trials, for each checkpoint
    that was reached (a grid study stops after its six points). ``trials_out``, if
    given, receives the study's trials in order.
    """
    import optuna

    from vpopt.search.gp import recommend
    from vpopt.search.space import SearchSpace
    from vpopt.search.trials import suggest_viewpoint

    space = space or SearchSpace()
    checkpoints = tuple(checkpoints or (n_trials,))
    config = _SimConfig(space)
    study = optuna.create_study(direction="maximize", sampler=sampler)
    if warm_start:
        for _, vp in space.paper_points():
            study.enqueue_trial(space.params(vp))

    def objective(trial: Any) -> float:
        vp = suggest_viewpoint(trial, config)
        return float(np.mean([landscape.noisy_score(vp.theta, vp.phi, s)[0] for s in seeds]))

    out: dict[int, Any] = {}
    done = 0
    for n in sorted(checkpoints):
        study.optimize(objective, n_trials=n - done)
        done = n
        trials = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
        pts = np.array([[t.params["theta"], t.params["phi"], space.zone().radius[0]]
                        for t in trials])
        vals = np.array([t.value for t in trials])
        out[n] = recommend(space.zone(), pts, vals, recommend_seed,
                           evaluated_only=evaluated_only)[0]
        if len(trials) < n:  # the sampler stopped the study (grid exhausted)
            break
    if trials_out is not None:
        trials_out.extend(study.get_trials(deepcopy=False))
    return out


@dataclass(frozen=True)
class _SimConfig:
    """The part of a StudyConfig that ``suggest_viewpoint`` reads."""

    search: Any
