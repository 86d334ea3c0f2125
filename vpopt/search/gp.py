"""A Gaussian process on the viewpoint sphere, and the posterior-mean recommendation.

The model is scikit-learn's ``GaussianProcessRegressor`` with
``ConstantKernel * Matern(nu=2.5) + WhiteKernel`` on :meth:`Zone.features` (the viewing
direction's unit vector), so distances are chords of the sphere: pan wraps around and a
neighbourhood is a spherical cap. The white-noise level is learned, because one trial's
value is the mean of a few noisy training runs; :meth:`SphereGP.predict` returns the
standard deviation of the *latent* mean function (noise removed), which is what an
acquisition or a recommendation should reason about.

:func:`recommend` is how a study names its answer: fit the model to every complete trial
and take the argmax of the posterior mean over dense candidates plus the evaluated points,
never the single luckiest trial.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel
from threadpoolctl import threadpool_limits

from vpopt._moved import forward
from vpopt.search.space import Zone, nearest, spread
from vpopt.search.space import candidate_points as _candidate_points


def chord(arc_deg: float) -> float:
    """The chord (unit-vector distance) of an arc of ``arc_deg`` degrees."""
    return 2.0 * float(np.sin(np.radians(arc_deg) / 2.0))


def _kernel(lengthscale: float | None) -> object:
    # Length scale is a chord: 0.05 is ~3 degrees of arc, 2 spans the sphere. Noise is in
    # units of the standardised trial values, so 1.0 would mean "all noise".
    matern = (Matern(length_scale=0.3, length_scale_bounds=(0.05, 2.0), nu=2.5)
              if lengthscale is None else
              Matern(length_scale=lengthscale, length_scale_bounds="fixed", nu=2.5))
    return (ConstantKernel(1.0, (1e-2, 1e2)) * matern
            + WhiteKernel(noise_level=0.1, noise_level_bounds=(1e-4, 1.0)))


#: Log-normal priors on the kernel's log-hyperparameters, in ``kernel.theta`` order
#: (signal variance, length scale, noise variance): medians 1, 0.25 chord (~14 degrees)
#: and 0.1. With ten noisy trials the plain likelihood is often maximised by a
#: degenerate "all noise, no structure" fit (length scale at its lower bound, noise at
#: its upper bound); the priors make the fit a MAP estimate that stays sensible there
#: and that the data overrule as trials accumulate. The length-scale prior admits
#: 5-10 degree features (its 10% quantile is ~6 degrees); a median of 30 degrees (the
#: first release) let a broad hill convince the model that nothing narrow exists.
_PRIOR_MEAN = np.log([1.0, 0.25, 0.1])
_PRIOR_SD = np.array([1.0, 0.75, 1.5])


def _map_optimizer(free: np.ndarray) -> Any:
    """sklearn's optimizer hook: L-BFGS-B on the negative log posterior, not likelihood.

    ``free`` selects the prior entries of the kernel's free hyperparameters (a fixed
    length scale drops out of ``kernel.theta``).
    """
    mu, sd = _PRIOR_MEAN[free], _PRIOR_SD[free]

    def optimizer(obj_func: Any, initial_theta: np.ndarray, bounds: np.ndarray
                  ) -> tuple[np.ndarray, float]:
        def objective(theta: np.ndarray) -> tuple[float, np.ndarray]:
            nll, grad = obj_func(theta, eval_gradient=True)
            z = (theta - mu) / sd
            return nll + 0.5 * float(z @ z), grad + z / sd

        res = minimize(objective, initial_theta, jac=True, method="L-BFGS-B",
                       bounds=bounds)
        return res.x, float(res.fun)
    return optimizer


class SphereGP:
    """GP regression of trial values on viewpoints of a :class:`Zone`.

    ``fit(points, values)`` standardises ``values`` and fits the kernel hyperparameters by
    MAP (``n_restarts`` random restarts drawn from ``random_state``, so a fit is a
    deterministic function of its inputs). ``lengthscale_deg`` fixes the length scale
    at that arc (signal and noise are still fitted): the sampler's global step uses a
    short fixed one so that unexplored caps stay uncertain.
    """

    def __init__(self, zone: Zone, random_state: int = 0, n_restarts: int = 2,
                 lengthscale_deg: float | None = None) -> None:
        self.zone = zone
        self.random_state = int(random_state)
        self.n_restarts = n_restarts
        self.lengthscale_deg = lengthscale_deg
        self._gp: GaussianProcessRegressor | None = None
        self._mean = 0.0
        self._scale = 1.0
        self._alpha: float | np.ndarray = 1e-8
        #: The known per-point noise variance given to :meth:`fit` (value units), or None.
        self.noise_floor: np.ndarray | None = None

    def fit(self, points: np.ndarray, values: np.ndarray,
            noise_variance: float | np.ndarray | None = None) -> SphereGP:
        """Fit to trial ``values`` at ``points``; ``noise_variance`` is an optional floor.

        ``noise_variance`` (value units: a number, or one per point) is each trial value's
        known noise variance, for example measured from the spread of its seeds (the
        worse-region map's caller measures it so). It enters the fit as a fixed
        per-point ``alpha`` (heteroscedastic), ``K = k(X, X) + diag(noise / scale^2) +
        white I``, and the WhiteKernel then learns only noise beyond it: a floor, not a
        cap. None (the default: the sampler's and the recommendation's fit) learns all of
        the noise from the values' scatter, which with short length scales can be far
        less than the seeds' spread (docs/search.md, "The worse region").
        """
        y = np.asarray(values, dtype=float).ravel()
        if len(y) < 1:
            raise ValueError("SphereGP.fit needs at least one complete trial")
        self._mean = float(y.mean())
        self._scale = float(y.std()) or 1.0
        self._alpha, self.noise_floor = 1e-8, None
        if noise_variance is not None:
            floor = np.broadcast_to(np.asarray(noise_variance, dtype=float), y.shape)
            if not np.all(np.isfinite(floor) & (floor >= 0)):
                raise ValueError("noise_variance must be finite and >= 0, got "
                                 f"{np.asarray(noise_variance).tolist()!r:.120}")
            self.noise_floor = floor.copy()
            self._alpha = floor / self._scale**2 + 1e-8
        fixed = self.lengthscale_deg is not None
        free = np.array([True, not fixed, True])
        self._gp = GaussianProcessRegressor(
            kernel=_kernel(chord(self.lengthscale_deg) if fixed else None), alpha=self._alpha,
            normalize_y=False, optimizer=_map_optimizer(free),
            n_restarts_optimizer=self.n_restarts if len(y) > 2 else 0,
            random_state=self.random_state)
        # One BLAS thread: these matrices are tiny and threads cost 10x (measured).
        with warnings.catch_warnings(), threadpool_limits(1):
            # Hyperparameters at a bound are expected with few points; not an error.
            warnings.simplefilter("ignore", ConvergenceWarning)
            self._gp.fit(self.zone.features(points), (y - self._mean) / self._scale)
        return self

    def condition_on(self, points: np.ndarray) -> SphereGP:
        """A copy that also "observes" ``points`` at their posterior mean (kriging believer).

        Used for trials other workers are running: the posterior sd collapses there, so
        the acquisition looks elsewhere, while the hyperparameters stay as fitted.
        """
        if len(points) == 0:
            return self
        gp = self._require()
        mean, _ = self.predict(points)
        x = np.vstack([gp.X_train_, self.zone.features(points)])
        y = np.concatenate([gp.y_train_, (mean - self._mean) / self._scale])
        other = SphereGP(self.zone, self.random_state, self.n_restarts, self.lengthscale_deg)
        other._mean, other._scale = self._mean, self._scale
        alpha: float | np.ndarray = 1e-8
        if self.noise_floor is not None:  # the believers are noise-free, the trials not
            alpha = np.concatenate([np.broadcast_to(self._alpha, len(gp.y_train_)),
                                    np.full(len(points), 1e-8)])
            other._alpha = alpha
            other.noise_floor = np.concatenate([self.noise_floor, np.zeros(len(points))])
        other._gp = GaussianProcessRegressor(kernel=gp.kernel_, alpha=alpha, optimizer=None)
        with threadpool_limits(1):
            other._gp.fit(x, y)
        return other

    def predict(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and latent standard deviation, in the units of the trial values."""
        gp = self._require()
        with threadpool_limits(1):
            mean, sd = gp.predict(self.zone.features(points), return_std=True)
        latent_var = np.maximum(sd**2 - self.noise_variance, 1e-12)
        return self._mean + self._scale * mean, self._scale * np.sqrt(latent_var)

    def predict_mean(self, points: np.ndarray) -> np.ndarray:
        """The posterior mean alone (no sd: a fraction of :meth:`predict`'s cost)."""
        gp = self._require()
        with threadpool_limits(1):
            mean = gp.predict(self.zone.features(points))
        return self._mean + self._scale * mean

    def difference(self, points: np.ndarray, reference: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and sd of the latent difference ``f(x) - f(r)``, jointly.

        ``reference`` is one point ``r``. With ``k`` the signal kernel (ConstantKernel *
        Matern, no noise term), ``L`` the Cholesky factor of the training covariance and
        ``v_x = L^-1 k(X, x)``::

            mean = m(x) - m(r)
            var  = var(x) + var(r) - 2 cov(x, r),   cov(x, r) = k(x, r) - v_x . v_r

        in value units (the standardised variances times ``scale^2``). The covariance
        term matters: near ``r`` the two are nearly the same unknown, and the difference
        is much surer than either value.
        """
        gp = self._require()
        from scipy.linalg import solve_triangular

        signal = gp.kernel_.k1
        x = self.zone.features(points)
        r = self.zone.features(np.asarray(reference, dtype=float).reshape(1, 3))
        with threadpool_limits(1):
            kx, kr = signal(x, gp.X_train_), signal(r, gp.X_train_)
            vx = solve_triangular(gp.L_, kx.T, lower=True, check_finite=False)
            vr = solve_triangular(gp.L_, kr.T, lower=True, check_finite=False)[:, 0]
            mean = (kx - kr) @ gp.alpha_
            var = (signal.diag(x) - np.sum(vx**2, axis=0) + signal.diag(r)[0] - vr @ vr
                   - 2.0 * (signal(x, r)[:, 0] - vx.T @ vr))
        return self._scale * mean, self._scale * np.sqrt(np.maximum(var, 0.0))

    @property
    def noise_variance(self) -> float:
        """Learned white-noise variance in standardised units."""
        return float(self._require().kernel_.k2.noise_level)

    @property
    def lengthscale(self) -> float:
        """The fitted (or fixed) length scale as a chord."""
        return float(self._require().kernel_.k1.k2.length_scale)

    @property
    def noise_sd(self) -> float:
        """Learned noise standard deviation of one trial value, in value units."""
        return self._scale * float(np.sqrt(self.noise_variance))

    def _require(self) -> GaussianProcessRegressor:
        if self._gp is None:
            raise RuntimeError("SphereGP.predict called before fit")
        return self._gp


@dataclass(frozen=True)
class Candidate:
    """A recommended viewpoint (trial coordinates) with the model's view of it."""

    theta: float
    phi: float
    radius: float
    posterior_mean: float
    posterior_sd: float
    nearest_trial: int | None = None
    nearest_distance: float | None = None

    def point(self) -> np.ndarray:
        return np.array([self.theta, self.phi, self.radius])


def recommend(zone: Zone, points: np.ndarray, values: np.ndarray, seed: int, *,
              n_top: int = 1, min_separation: float = 10.0, evaluated_only: bool = False,
              trial_numbers: list[int] | None = None, decimals: int = 1,
              prior: Any = None) -> list[Candidate]:
    """The ``n_top`` viewpoints with the highest posterior mean, ``min_separation`` apart.

    Contract: ``points`` are the complete trials' ``[theta, phi, radius]`` and ``values``
    their trial values (larger is better). With fewer than 3 trials there is no model
    worth the name and the best evaluated points are returned. New (model) points are
    rounded to ``decimals`` degrees so they are readable and cache-friendly; evaluated
    points keep their exact coordinates so their runs are reused. ``prior`` (a
    :class:`vpopt.search.prior.ScreenPrior`: a multi-fidelity study) makes the model the
    prior-mean one the sampler used, ``a + b s(x) + GP residual``; None (the default) is
    the plain SphereGP.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    values = np.asarray(values, dtype=float)
    numbers = list(range(len(points))) if trial_numbers is None else list(trial_numbers)
    if len(points) < 3:
        cands, mean, sd = points, values, np.zeros(len(values))
        chosen = list(np.argsort(-values)[:n_top])
    else:
        model = (SphereGP(zone, random_state=seed) if prior is None
                 else prior.model(zone, random_state=seed)).fit(points, values)
        fitted, _ = model.predict(points)
        cands = points
        if not evaluated_only:
            extra = _candidate_points(zone, points, np.argsort(-fitted), seed)
            cands = np.vstack([points, zone.clip(np.round(extra, decimals))])
        mean, sd = model.predict(cands)
        chosen = spread(cands, np.argsort(-mean, kind="stable"), n_top, min_separation)
    out = []
    for i in chosen:
        p = cands[i]
        k, d = nearest(p, points)  # the trial whose runs say most about it
        out.append(Candidate(float(p[0]), float(p[1]), float(p[2]), float(mean[i]),
                             float(sd[i]), numbers[k], d))
    return out


#: ``candidate_points`` moved to the sphere's geometry, :mod:`vpopt.search.space`.
__getattr__ = forward(__name__, {"candidate_points": "vpopt.search.space"})
