"""Synthetic objectives with a known optimum, for tests and the search benchmark.

Each objective here (``wrapped_peak``, ``narrow_peak``, ``sleepy_wrapped_peak``,
``burning_wrapped_peak``, ``always_fails``) is an
:class:`~vpopt.objective.base.Objective` like the real one, and returns a real
:class:`~vpopt.objective.result.RunResult`: a noisy learning curve of ``budget.n_logged``
logged rewards (capped at 2,000) whose score is its
``top_quartile_mean``, as in the paper. Everything is seeded by
``(landscape, viewpoint, seed)``, so a run is reproducible and two viewpoints
evaluated with the same seed share the seed's "luck" (a per-seed offset, like a good or
bad initialisation), which makes paired comparisons meaningful.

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

Cheap fidelities (a screen rung for multi-fidelity studies, ``docs/search.md``,
"Multi-fidelity"): :class:`ScreenField` is a biased, noisy view of a landscape whose
correlation with :meth:`Landscape.expected` over the zone is set exactly (0.7 by default);
``wrapped_peak_screen`` and ``narrow_peak_screen`` are its objectives (cached and logged
like the others, one logged value per run).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import time
import zlib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from vpopt.atomic import write_text_atomic
from vpopt.objective.base import Objective, RunSpec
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


def _cached(folder: Path, key: str) -> RunResult | None:
    """A synthetic run already in ``folder/<key>.json``, marked cached; else ``None``."""
    path = folder / f"{key}.json"
    if not path.exists():
        return None
    result = RunResult.from_dict(json.loads(path.read_text()))
    result.cached = True
    return result


def _store(name: str, viewpoint: Viewpoint, seed: int, budget: Budget,
           scene: SceneConfig | None, score: float, curve: list, t0: float, folder: Path,
           key: str) -> RunResult:
    """Write a computed synthetic run to ``folder/<key>.json`` and log it in ``calls.log``."""
    result = RunResult(
        viewpoint=viewpoint.to_dict(), seed=int(seed), budget=budget.to_dict(),
        scene=(scene or SceneConfig()).to_dict(), score=score, curve=curve,
        timings={"total": time.perf_counter() - t0}, versions=_versions(),
        run_dir=str(folder), cache_key=key, objective=f"{__name__}:{name}")
    write_text_atomic(folder / f"{key}.json", result.to_json())
    _append(folder / "calls.log", f"{key} {viewpoint.theta} {viewpoint.phi} {seed} {os.getpid()}")
    return result


def _burn(seconds: float) -> None:
    """Keep one core busy for ``seconds`` of this process's CPU time (a run's compute)."""
    end = time.process_time() + seconds
    x = 0.0
    while time.process_time() < end:
        for i in range(2000):
            x += math.sqrt(i)


def _evaluate(name: str, viewpoint: Viewpoint, seed: int, budget: Budget, runs_dir: Path,
              scene: SceneConfig | None, sleep: float = 0.0, burn: float = 0.0
              ) -> RunResult:
    key = _cache_key(name, viewpoint, seed, budget, scene)
    folder = Path(runs_dir) / "synthetic"
    if (done := _cached(folder, key)) is not None:
        return done
    folder.mkdir(parents=True, exist_ok=True)
    _append(folder / "started.log", f"{key} {viewpoint.theta} {viewpoint.phi} {seed} {os.getpid()}")
    t0 = time.perf_counter()
    if sleep > 0:
        time.sleep(sleep)
    _burn(burn)
    score, curve = LANDSCAPES[name].noisy_score(viewpoint.theta, viewpoint.phi, seed,
                                                budget.n_logged, budget.eval_every)
    return _store(name, viewpoint, seed, budget, scene, score, curve, t0, folder, key)


class SyntheticObjective(Objective):
    """``landscape``'s noisy score as an :class:`~vpopt.objective.base.Objective`.

    ``sleep_env`` names an environment variable of seconds to sleep before computing
    (default 0.5), for tests that kill a study mid-trial or run workers side by side;
    ``burn_env`` one of CPU seconds to burn (default 0.5), for the scaling benchmark.
    """

    version = "1"

    def __init__(self, attribute: str, landscape: str, sleep_env: str | None = None,
                 burn_env: str | None = None) -> None:
        self.name = f"{__name__}:{attribute}"
        self.landscape, self.sleep_env, self.burn_env = landscape, sleep_env, burn_env

    def evaluate(self, spec: RunSpec, viewpoint: Viewpoint, seed: int, *,
                 progress: bool = False) -> RunResult:
        sleep = float(os.environ.get(self.sleep_env, "0.5")) if self.sleep_env else 0.0
        burn = float(os.environ.get(self.burn_env, "0.5")) if self.burn_env else 0.0
        return _evaluate(self.landscape, viewpoint, seed, spec.budget, Path(spec.runs_dir),
                         spec.scene, sleep, burn)


class FailingObjective(Objective):
    """An objective that raises, for the failure-handling tests."""

    name, version = f"{__name__}:always_fails", "1"

    def evaluate(self, spec: RunSpec, viewpoint: Viewpoint, seed: int, *,
                 progress: bool = False) -> RunResult:
        raise RuntimeError(f"synthetic failure at {viewpoint.label()} seed {seed}")


#: The screen's defaults: its correlation with ``expected`` over the zone, its scale
#: ``c1`` (screen units per score unit) and the noise's share of what is not signal.
SCREEN_CORRELATION, SCREEN_SCALE, SCREEN_NOISE_SHARE = 0.7, 0.5, 0.2
#: Bumps of the smooth bias: how many, their width range (degrees) and the reference
#: sample the correlation is set on (area-uniform points of the default zone).
_BIAS_BUMPS, _BIAS_WIDTH, _REFERENCE_POINTS = 6, (30.0, 60.0), 4096


def _reference_sample(n: int, seed: int) -> np.ndarray:
    """``n`` scrambled-Sobol (pan, tilt) points, area-uniform over pan [0, 360) and tilt
    [10, 85] (the default search zone): the same points as ``vpopt.search.space``'s
    ``SearchSpace().zone().qmc(n, seed)``, drawn here so this layer imports no search code
    (a test checks the two agree)."""
    from scipy.stats import qmc  # lazily: scipy.stats costs a second to import

    m = max(0, math.ceil(math.log2(max(n, 1))))
    u = qmc.Sobol(d=3, scramble=True, rng=np.random.default_rng(seed)).random_base2(m)[:n]
    lo, hi = np.sin(np.radians([10.0, 85.0]))
    pan = np.mod(u[:, 0] * 360.0, 360.0)
    tilt = np.clip(np.degrees(np.arcsin(np.clip(lo + u[:, 1] * (hi - lo), -1.0, 1.0))),
                   10.0, 85.0)
    return np.column_stack([pan, tilt])
#: The most |corr(e, g)| a bias draw may have (else the next draw is taken).
_BIAS_MAX_CORRELATION = 0.2


@dataclass(frozen=True)
class ScreenField:
    """A cheap, biased view of ``landscape``: the synthetic screen rung.

    With ``e(x) = landscape.expected(x)`` and ``g(x)`` a smooth bias (``_BIAS_BUMPS``
    Gaussian bumps of random sign, centre and width 30-60 degrees, drawn from
    ``bias_seed``; redrawn, deterministically, until ``|corr_R(e, g)| <= 0.2``, so the
    bias is a distortion, not a second copy of the landscape), standardised over the
    reference sample ``R`` (4096 area-uniform points of the default zone, pan [0, 360],
    tilt [10, 85]) to mean 0 and sd 1::

        screen(x) = c1 (e(x) - BASE) + k g(x) + noise,   noise ~ N(0, sigma^2) per run
        sigma^2 = share * c1^2 var_R(e) (1 / rho^2 - 1)

    and ``k > 0`` the root of ``corr_R(screen, e) = rho``: with ``a = c1 sd_R(e)`` and
    ``r = corr_R(e, g)``, ``(a + k r) / sqrt(a^2 + k^2 + 2 a k r + sigma^2) = rho``, i.e.
    ``(r^2 - rho^2) k^2 + 2 a r (1 - rho^2) k + a^2 (1 - rho^2) - rho^2 sigma^2 = 0``
    (one positive root, as ``r^2 < rho^2``). So the correlation is ``rho =
    correlation`` exactly over R, in expectation over the noise; ``c1 = scale``,
    ``share = noise_share`` (the noise's part of what is not signal, were ``g``
    uncorrelated with ``e``). The noise is deterministic in ``(landscape, bias_seed,
    viewpoint, seed)``.
    """

    landscape: Landscape
    correlation: float = SCREEN_CORRELATION
    bias_seed: int = 0
    scale: float = SCREEN_SCALE
    noise_share: float = SCREEN_NOISE_SHARE

    def __post_init__(self) -> None:
        if not 0.0 < self.correlation < 1.0 or not 0.0 <= self.noise_share <= 1.0:
            raise ValueError(f"ScreenField: correlation must be in (0, 1) and noise_share "
                             f"in [0, 1], got {self.correlation!r}, {self.noise_share!r}")

    def _raw_bias(self, theta: np.ndarray | float, phi: np.ndarray | float,
                  draw: int) -> np.ndarray:
        rng = np.random.default_rng([zlib.crc32(self.landscape.name.encode()), 71,
                                     int(self.bias_seed), int(draw)])
        n = _BIAS_BUMPS
        bumps = tuple(zip(rng.uniform(0.0, 360.0, n),
                          np.degrees(np.arcsin(rng.uniform(0.0, 1.0, n))),
                          rng.uniform(*_BIAS_WIDTH, n), rng.normal(0.0, 1.0, n), strict=True))
        return Landscape("bias", bumps).expected(theta, phi) / HEIGHT - BASE / HEIGHT

    @cached_property
    def _calibration(self) -> tuple[int, float, float, float, float]:
        """``(draw, mean_g, sd_g, k, sigma)`` over the reference sample (class doc)."""
        ref = _reference_sample(_REFERENCE_POINTS, 12345)
        e = self.landscape.expected(ref[:, 0], ref[:, 1])
        for draw in range(1000):  # pragma: no branch - a draw with |r| <= 0.2 comes soon
            raw = self._raw_bias(ref[:, 0], ref[:, 1], draw)
            r = float(np.corrcoef(e, raw)[0, 1])
            if abs(r) <= _BIAS_MAX_CORRELATION:
                break
        mean_g, sd_g, rho = float(raw.mean()), float(raw.std()) or 1.0, self.correlation
        a = self.scale * float(np.std(e))
        sigma2 = self.noise_share * a**2 * (1.0 / rho**2 - 1.0)
        coeffs = [r**2 - rho**2, 2 * a * r * (1 - rho**2), a**2 * (1 - rho**2) - rho**2 * sigma2]
        k = max(float(np.real(x)) for x in np.roots(coeffs))
        return draw, mean_g, sd_g, k, float(np.sqrt(sigma2))

    @property
    def noise_sd(self) -> float:
        """``sigma``: the sd of one run's noise, in screen units."""
        return self._calibration[4]

    def bias(self, theta: np.ndarray | float, phi: np.ndarray | float) -> np.ndarray:
        """``g(x)``: the smooth bias, mean 0 and sd 1 over R."""
        draw, mean_g, sd_g, _, _ = self._calibration
        return (self._raw_bias(theta, phi, draw) - mean_g) / sd_g

    def expected(self, theta: np.ndarray | float, phi: np.ndarray | float) -> np.ndarray:
        """The noise-free screen ``c1 (e - BASE) + k g``, broadcasting."""
        k = self._calibration[3]
        return (self.scale * (self.landscape.expected(theta, phi) - BASE)
                + k * self.bias(theta, phi))

    def score(self, theta: float, phi: float, seed: int) -> float:
        """One screen run: ``expected`` plus the run's noise (deterministic)."""
        rng = np.random.default_rng(_entropy(f"screen:{self.landscape.name}", theta, phi,
                                             seed) + [int(self.bias_seed)])
        return float(self.expected(theta, phi)) + rng.normal(0.0, self.noise_sd)


def _evaluate_screen(name: str, screen: ScreenField, viewpoint: Viewpoint, seed: int,
                     budget: Budget, runs_dir: Path, scene: SceneConfig | None) -> RunResult:
    key = _cache_key(f"screen:{name}", viewpoint, seed, budget, scene)
    folder = Path(runs_dir) / "synthetic"
    if (done := _cached(folder, key)) is not None:
        return done
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    score = screen.score(viewpoint.theta, viewpoint.phi, seed)
    return _store(name, viewpoint, seed, budget, scene, score, [(1, score)], t0, folder, key)


class SyntheticScreenObjective(Objective):
    """``ScreenField(landscape)`` as an :class:`~vpopt.objective.base.Objective`: a cheap
    rung (microseconds a run) for multi-fidelity studies and their tests."""

    version, fidelity, expected_cost_s = "1", "synthetic-screen", 1e-3

    def __init__(self, attribute: str, landscape: str) -> None:
        self.name, self.landscape = f"{__name__}:{attribute}", landscape
        self.attribute = attribute

    @cached_property
    def field(self) -> ScreenField:
        return ScreenField(LANDSCAPES[self.landscape])

    def evaluate(self, spec: RunSpec, viewpoint: Viewpoint, seed: int, *,
                 progress: bool = False) -> RunResult:
        return _evaluate_screen(self.attribute, self.field, viewpoint, seed, spec.budget,
                                Path(spec.runs_dir), spec.scene)


#: Optimum at pan 350, tilt 38: its basin crosses the pan wrap at 0/360.
wrapped_peak = SyntheticObjective("wrapped_peak", "wrapped_peak")
#: Narrow optimum at pan 210, tilt 45, next to a broad decoy hill.
narrow_peak = SyntheticObjective("narrow_peak", "narrow_peak")
#: ``wrapped_peak`` that first sleeps ``$VPOPT_SYNTHETIC_SLEEP`` seconds (default 0.5).
sleepy_wrapped_peak = SyntheticObjective("sleepy_wrapped_peak", "wrapped_peak",
                                         "VPOPT_SYNTHETIC_SLEEP")
#: ``wrapped_peak`` that first burns ``$VPOPT_SYNTHETIC_BURN`` CPU seconds (default 0.5).
burning_wrapped_peak = SyntheticObjective("burning_wrapped_peak", "wrapped_peak",
                                          burn_env="VPOPT_SYNTHETIC_BURN")
always_fails = FailingObjective()
#: The screen rungs of ``wrapped_peak`` and ``narrow_peak`` (``ScreenField``, rho = 0.7).
wrapped_peak_screen = SyntheticScreenObjective("wrapped_peak_screen", "wrapped_peak")
narrow_peak_screen = SyntheticScreenObjective("narrow_peak_screen", "narrow_peak")
