"""The screen as the sphere GP's prior mean: ``m(x) = a + b s(x)``, the GP models the rest.

A multi-fidelity study (``[fidelities]``, ``docs/search.md``, "Multi-fidelity") maps a
cheap screen rung over the whole zone before the search. The search's model then reads::

    y_i = a + b s(x_i) + g(x_i) + e_i,    g ~ GP(0, k) (the SphereGP kernel), e_i noise

- ``s(x)`` (:class:`ScreenSurface`): the screen table interpolated smoothly, the
  posterior mean of a :class:`~vpopt.search.gp.SphereGP` fitted to the screen's
  per-point mean scores (Matern 5/2 on the viewing direction, MAP hyperparameters, its
  white noise learned, so a noisy screen is smoothed, not interpolated exactly);
- ``a, b`` (:func:`fit_scale`): least squares of the decision-rung trial values on
  ``s`` at the trials, ``b`` constrained to ``b >= 0`` (a higher screen never means a
  lower score; where the trials say otherwise the prior is flat, ``m = mean(y)``, and
  the model is the plain search's up to the standardisation)::

      b = max(0, cov(s_i, y_i) / var(s_i)),   a = mean(y) - b mean(s_i)

- ``g``: a :class:`~vpopt.search.gp.SphereGP` fitted to the residuals
  ``y_i - m(x_i)`` (its own standardisation, priors and learned noise).

The posterior is ``mean(x) = m(x) + E[g(x) | residuals]`` with ``sd(x)`` the residual
GP's latent sd: :class:`PriorMeanGP` has :class:`~vpopt.search.gp.SphereGP`'s
interface (``fit``, ``predict``, ``condition_on``, ``difference``, noise and length-scale
properties), so the sampler, the recommendation and the worse-region map can use it in
the GP's place. Everything is a deterministic function of the screen table, the trials
and the seeds, so a resumed study rebuilds the same model.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np

from vpopt.search.gp import SphereGP
from vpopt.search.space import Zone

#: The screen interpolant's hyperparameters are fitted on at most this many points (the
#: first of the Sobol sequence, themselves spread over the zone), then it conditions on
#: all of them with that kernel: a fit costs O(n^3) per likelihood evaluation.
FIT_POINTS = 512


def fit_scale(s: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """``(a, b)`` of ``y ~ a + b s`` by least squares with ``b >= 0`` (module doc)."""
    s, y = np.asarray(s, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    sc = s - s.mean()
    ss = float(sc @ sc)
    b = max(0.0, float(sc @ (y - y.mean())) / ss) if ss > 1e-12 * max(len(s), 1) else 0.0
    return float(y.mean() - b * s.mean()), b


def slope_se(s: np.ndarray, y: np.ndarray, a: float, b: float) -> float:
    """The least-squares standard error of ``b`` in ``y ~ a + b s``: ``sqrt(SSR / (n - 2) /
    sum (s - mean s)^2)``; infinite with fewer than 3 trials or no spread in ``s``."""
    s, y = np.asarray(s, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    ss = float(((s - s.mean()) ** 2).sum())
    if len(y) < 3 or ss <= 1e-12 * max(len(s), 1):
        return float("inf")
    return float(np.sqrt(((y - a - b * s) ** 2).sum() / (len(y) - 2) / ss))


class ScreenSurface:
    """``s(x)``: the screen's per-point mean scores, interpolated by a SphereGP.

    ``lengthscale_deg`` fixes the interpolant's length scale (signal and noise are still
    fitted); a study fixes it at the sampler's ``explore_lengthscale``, the smallest
    feature the search looks for. Learned instead, it is set by the screen's broadest
    structure (about 33 degrees on the synthetic screens) and smooths a 9-degree peak
    to half its height, as a learned length scale does to the search's own GP.
    """

    def __init__(self, zone: Zone, points: np.ndarray, scores: np.ndarray,
                 random_state: int = 0, lengthscale_deg: float | None = None) -> None:
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        scores = np.asarray(scores, dtype=float).ravel()
        if len(points) != len(scores) or len(points) < 3:
            raise ValueError(f"ScreenSurface needs >= 3 points with one score each, got "
                             f"{len(points)} points and {len(scores)} scores")
        if not np.all(np.isfinite(scores)):
            raise ValueError("ScreenSurface: the screen's scores must be finite")
        self.zone, self.n_points = zone, len(points)
        self.gp = SphereGP(zone, random_state=random_state,
                           lengthscale_deg=lengthscale_deg).fit(points[:FIT_POINTS],
                                                                scores[:FIT_POINTS])
        if len(points) > FIT_POINTS:
            self.gp = _refit_fixed(self.gp, points, scores)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        return self.gp.predict_mean(np.asarray(points, dtype=float).reshape(-1, 3))

    def record(self) -> dict[str, Any]:
        """The interpolant as ``best.json`` states it."""
        chord = self.gp.lengthscale
        return {"method": "SphereGP posterior mean of the screen's per-point mean scores",
                "points": self.n_points,
                "lengthscale_deg": float(np.degrees(2 * np.arcsin(min(chord, 2.0) / 2))),
                "noise_sd": self.gp.noise_sd}


def _refit_fixed(fitted: SphereGP, points: np.ndarray, scores: np.ndarray) -> SphereGP:
    """``fitted``'s kernel conditioned on every point (no hyperparameter search)."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from threadpoolctl import threadpool_limits

    out = copy.copy(fitted)
    out._mean, out._scale = float(scores.mean()), float(scores.std()) or 1.0
    out._gp = GaussianProcessRegressor(kernel=fitted._require().kernel_, alpha=1e-8,
                                       optimizer=None)
    with threadpool_limits(1):
        out._gp.fit(fitted.zone.features(points), (scores - out._mean) / out._scale)
    return out


class PriorMeanGP:
    """The residual SphereGP around the prior mean ``a + b s(x)`` (module doc)."""

    def __init__(self, zone: Zone, surface: ScreenSurface, random_state: int = 0,
                 n_restarts: int = 2, lengthscale_deg: float | None = None) -> None:
        self.zone, self.surface = zone, surface
        self.residual = SphereGP(zone, random_state=random_state, n_restarts=n_restarts,
                                 lengthscale_deg=lengthscale_deg)
        self.a, self.b, self.b_se = 0.0, 0.0, 0.0
        self.correlation: float | None = None

    def fit(self, points: np.ndarray, values: np.ndarray,
            noise_variance: float | np.ndarray | None = None) -> PriorMeanGP:
        """Fit ``a, b`` on the trials, then the residual GP (``noise_variance`` as in
        :meth:`SphereGP.fit`)."""
        y = np.asarray(values, dtype=float).ravel()
        s = self.surface(points)
        self.a, self.b = fit_scale(s, y)
        self.b_se = slope_se(s, y, self.a, self.b)
        self.correlation = (float(np.corrcoef(s, y)[0, 1])
                            if len(y) > 2 and s.std() > 0 and y.std() > 0 else None)
        self.residual.fit(points, y - self.prior(s), noise_variance)
        return self

    def prior(self, s: np.ndarray) -> np.ndarray:
        """``m = a + b s`` of screen values ``s``."""
        return self.a + self.b * np.asarray(s, dtype=float)

    def predict(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean ``m(x) + E[g(x)]`` and the latent sd, in trial-value units."""
        mean, sd = self.residual.predict(points)
        return self.prior(self.surface(points)) + mean, sd

    def condition_on(self, points: np.ndarray) -> PriorMeanGP:
        """A copy whose residual also "observes" ``points`` at its posterior mean."""
        if len(points) == 0:
            return self
        other = copy.copy(self)
        other.residual = self.residual.condition_on(points)
        return other

    def difference(self, points: np.ndarray, reference: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
        """Mean and sd of ``f(x) - f(r)``: ``b (s(x) - s(r))`` plus the residual's. The
        slope is fitted on the trials, so its standard error adds ``b_se |s(x) - s(r)|``
        in quadrature: a map drawn from the screen is only as sure as the slope that
        scales it (the worse-region map's use; the search ranks by the mean)."""
        mean, sd = self.residual.difference(points, reference)
        ref = np.asarray(reference, dtype=float).reshape(1, 3)
        gap = self.surface(points) - self.surface(ref)[0]
        return self.b * gap + mean, np.sqrt(sd**2 + (self.b_se * gap) ** 2)

    @property
    def noise_variance(self) -> float:
        return self.residual.noise_variance

    @property
    def noise_sd(self) -> float:
        return self.residual.noise_sd

    @property
    def noise_floor(self) -> np.ndarray | None:
        return self.residual.noise_floor

    @property
    def lengthscale(self) -> float:
        return self.residual.lengthscale

    def record(self) -> dict[str, Any]:
        """The fitted prior as ``best.json`` states it."""
        return {"model": "m(x) = a + b s(x); the sphere GP models y - m(x)",
                "a": self.a, "b": self.b, "b_se": self.b_se,
                "correlation_at_trials": self.correlation,
                "residual_noise_sd": self.noise_sd,
                "residual_lengthscale_deg": float(
                    np.degrees(2 * np.arcsin(min(self.lengthscale, 2.0) / 2)))}


@dataclass(frozen=True)
class ScreenPrior:
    """What the sampler and the recommendation need of a screen: its surface."""

    surface: ScreenSurface

    def model(self, zone: Zone, random_state: int = 0, n_restarts: int = 2,
              lengthscale_deg: float | None = None) -> PriorMeanGP:
        """An unfitted :class:`PriorMeanGP` (``SphereGP``'s constructor arguments)."""
        return PriorMeanGP(zone, self.surface, random_state, n_restarts, lengthscale_deg)

    @classmethod
    def from_table(cls, zone: Zone, points: np.ndarray, scores: np.ndarray,
                   random_state: int = 0, lengthscale_deg: float | None = None
                   ) -> ScreenPrior:
        return cls(ScreenSurface(zone, points, scores, random_state, lengthscale_deg))
