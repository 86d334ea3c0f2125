"""The map of the worse region: where the study's GP is sure a viewpoint is worse by delta.

For a recommendation ``r`` and a margin ``delta > 0``, a viewpoint ``x`` of the searched
zone is *flagged* when the posterior probability that it is worse than ``r`` by more
than ``delta`` reaches ``level`` (0.95)::

    P(x) = P(f(x) < f(r) - delta | trials) = Phi((-delta - m(x, r)) / s(x, r))

where ``m`` and ``s`` are the mean and sd of the *latent* difference ``f(x) - f(r)``
under the sphere GP's joint posterior (:meth:`SphereGP.difference`: ``s^2 = var(x) +
var(r) - 2 cov(x, r)``, noise removed; ``f(r)`` is uncertain too, and near ``r`` the two
are almost the same unknown). The zone is cut into pan x tilt cells; a cell's area on the
unit sphere is ``d_pan (sin(tilt_hi) - sin(tilt_lo))`` (radians), so the flagged *share*
of the zone is area-weighted, not a share of cells (cells near the pole are small). A
periodic pan range wraps: the cells tile it once, whatever its representation
([0, 360] or [-180, 180]), and the GP's inputs are unit vectors.

The claim is only as good as the GP's noise model. The search's fit learns the noise from
the trial values' scatter, and with short length scales it can explain noise as signal
(the committed ``sphere-standard`` study: learned noise sd 0.55 against a measured 1.27 of
the 2-seed trial mean), which shrinks ``s`` and flags viewpoints that are not worse.
:func:`replicate_noise` measures the noise from the seeds' spread instead, and
:func:`worse_region` takes it as a per-trial floor (``noise_variance``): measured, the
map is honest on the synthetic landscapes (docs/search.md, "The worse region").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vpopt.search.gp import SphereGP
from vpopt.search.space import Zone

#: Pan x tilt cells of the map: 5 x 2.5 degrees over the default zone.
N_GRID = (72, 30)


@dataclass(frozen=True)
class NoiseEstimate:
    """Noise of a trial value (the mean of its seeds), measured from the seeds' spread.

    ``variance`` is the noise variance of each trial's value (value units), ``run_sd``
    the per-run sd behind it, ``df`` its degrees of freedom. ``method``: ``two-way`` (every
    trial ran the same seeds: the residual of ``score = trial + seed + e``, whose seed
    term is common to every trial and cancels in any difference of trial values) or
    ``pooled`` (the pooled within-trial variance). ``pooled_run_sd`` is the latter,
    always, for comparison.
    """

    variance: tuple[float, ...]
    run_sd: float
    df: int
    method: str
    pooled_run_sd: float

    @property
    def trial_sd(self) -> float:
        """The sd of a typical trial value's noise (root of the mean variance)."""
        return float(np.sqrt(np.mean(self.variance)))

    def to_dict(self) -> dict[str, Any]:
        return {"method": self.method, "run_sd": self.run_sd, "df": self.df,
                "trial_sd": self.trial_sd, "pooled_run_sd": self.pooled_run_sd}


def replicate_noise(seed_scores: Sequence[Sequence[float]],
                    shared_seeds: bool = True) -> NoiseEstimate:
    """Per-trial noise variances from each trial's per-seed scores.

    Pooled within-trial variance: ``s^2 = sum_i sum_j (y_ij - ybar_i)^2 / sum_i (n_i - 1)``.
    With ``shared_seeds`` and every trial on the same ``J >= 2`` seeds (a study's seed
    list: trial seeds are its first entries), the seed's own effect is removed:
    ``s^2 = sum_ij (y_ij - ybar_i. - ybar_.j + ybar..)^2 / ((I - 1)(J - 1))``. Trial ``i``'s
    value has noise variance ``s^2 / n_i`` (``s^2 / 2`` for a 2-seed trial).
    """
    rows = [np.asarray(s, dtype=float).ravel() for s in seed_scores]
    n = np.array([len(r) for r in rows])
    if not rows or not all(np.all(np.isfinite(r)) for r in rows) or (n < 1).any():
        raise ValueError(f"seed_scores must be finite scores, one list per trial, got "
                         f"{[list(r) for r in rows]!r:.200}")
    dof = int(np.sum(n - 1))
    if dof < 1:
        raise ValueError("seed_scores must hold a trial with 2 or more seeds, got "
                         f"{[int(k) for k in n]} seeds per trial")
    pooled = float(sum(np.sum((r - r.mean()) ** 2) for r in rows) / dof)
    s2, method = pooled, "pooled"
    if shared_seeds and len(rows) >= 2 and len(set(n)) == 1 and n[0] >= 2:
        y = np.vstack(rows)
        res = y - y.mean(axis=1, keepdims=True) - y.mean(axis=0, keepdims=True) + y.mean()
        dof = (y.shape[0] - 1) * (y.shape[1] - 1)
        s2, method = float(np.sum(res**2) / dof), "two-way"
    return NoiseEstimate(tuple(float(v) for v in s2 / n), math.sqrt(s2), dof, method,
                         math.sqrt(pooled))


@dataclass(frozen=True, eq=False)
class WorseRegion:
    """The map of :func:`worse_region` (module docstring for the formula).

    ``probability`` and ``flagged`` are ``(n_tilt, n_pan)`` arrays over the cells whose
    edges are ``pan_edges`` (trial coordinates) and ``tilt_edges``; ``area`` the cells'
    areas (steradians); ``share`` the flagged share of the zone's area.
    ``trial_probability`` is ``P`` at each trial's own point; ``trials_inside`` the
    numbers of the trials with ``P >= level``.
    """

    level: float
    delta: float
    recommendation: tuple[float, float, float]
    rec_mean: float
    rec_sd: float
    pan_edges: np.ndarray
    tilt_edges: np.ndarray
    area: np.ndarray
    probability: np.ndarray
    flagged: np.ndarray
    share: float
    trial_probability: np.ndarray
    trials_inside: tuple[int, ...]
    trial_points: np.ndarray = field(repr=False)
    noise: dict[str, Any] = field(default_factory=dict)
    #: a multi-fidelity study's model as fitted for the map (``PriorMeanGP.record``)
    prior: dict[str, Any] | None = None

    def cells(self, decimals: int = 2) -> list[list[float]]:
        """Flagged cells merged along pan: ``[pan_lo, pan_hi, tilt_lo, tilt_hi]`` rectangles."""
        out = []
        for j, row in enumerate(self.flagged):
            padded = np.concatenate([[False], row, [False]]).astype(int)
            starts = np.flatnonzero(np.diff(padded) == 1)
            stops = np.flatnonzero(np.diff(padded) == -1)
            for a, b in zip(starts, stops, strict=True):
                out.append([round(float(v), decimals) for v in (
                    self.pan_edges[a], self.pan_edges[b],
                    self.tilt_edges[j], self.tilt_edges[j + 1])])
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-clean: plain floats and ints, the flagged cells as merged rectangles."""
        inside = np.flatnonzero(self.trial_probability >= self.level)  # trials_inside's
        theta, phi, radius = self.recommendation
        return {
            "level": self.level, "delta": self.delta, "share": self.share,
            "recommendation": {"theta": theta, "phi": phi, "radius": radius,
                               "posterior_mean": self.rec_mean,
                               "posterior_sd": self.rec_sd},
            "grid": {"n_pan": int(self.flagged.shape[1]), "n_tilt": int(self.flagged.shape[0]),
                     "pan": [float(self.pan_edges[0]), float(self.pan_edges[-1])],
                     "tilt": [float(self.tilt_edges[0]), float(self.tilt_edges[-1])]},
            "cells": self.cells(),
            "n_trials": int(len(self.trial_probability)),
            "trials_inside": [
                {"number": n, "theta": float(self.trial_points[k, 0]),
                 "phi": float(self.trial_points[k, 1]),
                 "probability": round(float(self.trial_probability[k]), 4)}
                for n, k in zip(self.trials_inside, inside, strict=True)],
            "noise": dict(self.noise),
        } | ({} if self.prior is None else {"prior": dict(self.prior)})


def _finite(name: str, value: Any, low: float = -math.inf, high: float = math.inf,
            open_low: bool = False, open_high: bool = False) -> float:
    ok = isinstance(value, int | float | np.floating | np.integer) and not isinstance(
        value, bool) and math.isfinite(float(value))
    v = float(value) if ok else math.nan
    ok = ok and (v > low if open_low else v >= low) and (v < high if open_high else v <= high)
    if not ok:
        lo, hi = ("(" if open_low else "[") + f"{low:g}", f"{high:g}" + (")" if open_high
                                                                          else "]")
        raise ValueError(f"{name} must be a finite number in {lo}, {hi}, got {value!r}")
    return v


def _array(name: str, value: Any) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers, got {value!r:.120}") from None


def _check(zone: Zone, points: Any, values: Any, recommendation: Any, delta: Any,
           level: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    delta = _finite("delta", delta, 0.0, open_low=True)
    level = _finite("level", level, 0.0, 1.0, open_low=True, open_high=True)
    pts, vals = _array("points", points), _array("values", values).ravel()
    if pts.ndim != 2 or pts.shape[1] != 3 or not np.all(np.isfinite(pts)):
        raise ValueError(f"points must be finite (n, 3) [theta, phi, radius] rows, got "
                         f"shape {pts.shape}")
    if len(vals) != len(pts) or not np.all(np.isfinite(vals)) or len(vals) < 3:
        raise ValueError(f"values must be {len(pts)} finite numbers (one per point, at "
                         f"least 3), got {np.asarray(values).tolist()!r:.120}")
    rec = _array("recommendation", recommendation).ravel()
    if len(rec) == 2:
        rec = np.append(rec, zone.radius[0])
    theta = zone.to_pan(rec[0]) if len(rec) == 3 and np.all(np.isfinite(rec)) else None
    if theta is None or not zone.contains(theta, rec[1], rec[2]):
        raise ValueError(f"recommendation must be a [theta, phi(, radius)] inside the zone "
                         f"{zone}, got {np.asarray(recommendation).tolist()!r}")
    return pts, vals, np.array([theta, rec[1], rec[2]]), delta, level


def _grid(zone: Zone, n_grid: tuple[int, int], radius: float
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cell centres ``(n_tilt * n_pan, 3)``, pan and tilt edges, and the cells' areas."""
    if not (len(n_grid) == 2 and all(isinstance(k, int) and k >= 1 for k in n_grid)):
        raise ValueError(f"n_grid must be two positive integers (pan, tilt cells), got "
                         f"{n_grid!r}")
    pan = np.linspace(zone.pan[0], zone.pan[1], n_grid[0] + 1)
    tilt = np.linspace(zone.tilt[0], zone.tilt[1], n_grid[1] + 1)
    tc, pc = (pan[:-1] + pan[1:]) / 2, (tilt[:-1] + tilt[1:]) / 2
    tt, pp = np.meshgrid(tc, pc)
    centres = np.column_stack([tt.ravel(), pp.ravel(), np.full(tt.size, radius)])
    area = np.outer(np.diff(np.sin(np.radians(tilt))), np.radians(np.diff(pan)))
    return centres, pan, tilt, area


def probability_worse(model: SphereGP, points: np.ndarray, reference: np.ndarray,
                      delta: float) -> np.ndarray:
    """``P(f(x) < f(r) - delta) = Phi((-delta - m) / s)`` for each row ``x`` of ``points``."""
    from scipy.stats import norm

    mean, sd = model.difference(points, reference)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sd > 1e-12, (-delta - mean) / sd, np.where(mean < -delta, np.inf, -np.inf))
    return norm.cdf(z)


def worse_region(zone: Zone, points: Any, values: Any, recommendation: Any, delta: float,
                 level: float = 0.95, *, noise_variance: Any = None, seed: int = 0,
                 n_grid: tuple[int, int] = N_GRID, trial_numbers: Sequence[int] | None = None,
                 model: SphereGP | None = None, prior: Any = None) -> WorseRegion:
    """The part of ``zone`` worse than ``recommendation`` by ``delta`` with P >= ``level``.

    ``points`` are the trials' ``[theta, phi, radius]``, ``values`` their trial values
    (larger is better), ``recommendation`` a ``[theta, phi(, radius)]`` in the zone. The
    sphere GP (``SphereGP(zone, random_state=seed)``) is fitted to them with
    ``noise_variance`` (value units, one number or one per trial; e.g.
    :func:`replicate_noise`'s ``variance``) as each trial's known noise floor, or, if
    None, with the noise learned as the search learns it; ``model`` is an already fitted
    one; ``prior`` (a multi-fidelity study's :class:`~vpopt.search.prior.ScreenPrior`)
    makes it the study's own model, the screen's ``a + b s(x)`` plus the residual GP,
    with the slope's standard error in the difference's sd. The map is at the
    recommendation's radius, on ``n_grid`` (pan, tilt) cells.
    """
    pts, vals, rec, delta, level = _check(zone, points, values, recommendation, delta, level)
    numbers = list(range(len(pts))) if trial_numbers is None else list(trial_numbers)
    if len(numbers) != len(pts):
        raise ValueError(f"trial_numbers must have {len(pts)} entries, got {len(numbers)}")
    if model is None:
        model = (SphereGP(zone, random_state=seed) if prior is None
                 else prior.model(zone, random_state=seed)).fit(pts, vals, noise_variance)
    centres, pan, tilt, area = _grid(zone, tuple(n_grid), float(rec[2]))
    prob = probability_worse(model, centres, rec, delta).reshape(area.shape)
    flagged = prob >= level
    at_trials = probability_worse(model, pts, rec, delta)
    rec_mean, rec_sd = (float(a[0]) for a in model.predict(rec[None, :]))
    floor = model.noise_floor
    noise = {"model": "learned" if floor is None else "measured",
             "learned_sd": model.noise_sd,
             "trial_sd": float(np.sqrt(np.mean(floor) + model.noise_sd**2))
             if floor is not None else model.noise_sd,
             "lengthscale_deg": float(np.degrees(2 * np.arcsin(model.lengthscale / 2)))}
    return WorseRegion(
        level, delta, (float(rec[0]), float(rec[1]), float(rec[2])), rec_mean, rec_sd,
        pan, tilt, area, prob, flagged, float(area[flagged].sum() / area.sum()), at_trials,
        tuple(int(numbers[k]) for k in np.flatnonzero(at_trials >= level)), pts, noise,
        model.record() if prior is not None else None)


def worse_region_record(zone: Zone, points: Any, values: Any, recommendation: Any,
                        delta: float, seed: int = 0, *,
                        seed_scores: Sequence[Sequence[float]] | None = None,
                        trial_numbers: Sequence[int] | None = None,
                        level: float = 0.95, prior: Any = None) -> dict[str, Any]:
    """``best.json``'s ``worse_region`` entry: :meth:`WorseRegion.to_dict` plus the noise.

    ``seed_scores`` (each trial's per-seed scores, in the study's seed order) measure the
    noise (:func:`replicate_noise`), which the GP then takes as its floor; without them
    the noise is the GP's learned one and the record says ``"model": "learned"``.
    """
    estimate = None if seed_scores is None else replicate_noise(seed_scores)
    if estimate is not None and len(estimate.variance) != len(np.asarray(values).ravel()):
        raise ValueError(f"seed_scores must have one entry per trial "
                         f"({len(np.asarray(values).ravel())}), got {len(estimate.variance)}")
    region = worse_region(zone, points, values, recommendation, delta, level, seed=seed,
                          noise_variance=None if estimate is None else
                          np.array(estimate.variance), trial_numbers=trial_numbers,
                          prior=prior)
    out = region.to_dict()
    if estimate is not None:
        out["noise"]["estimate"] = estimate.to_dict()
    out["method"] = ("sphere GP posterior of f(x) - f(rec), P(f(x) < f(rec) - delta) >= "
                     "level, area-weighted share of the zone at the recommendation's radius"
                     + ("" if prior is None else "; the GP is the residual around the "
                        "screen's prior mean a + b s(x), the slope's standard error in the "
                        "difference's sd"))
    return out
