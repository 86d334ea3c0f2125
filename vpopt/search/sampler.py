"""``SphereGPSampler``: Bayesian optimisation of a camera viewpoint on the sphere.

Optuna has no periodic parameter, and TPE or Optuna's GP treat pan as a line, so the
optimum at pan = 359 and a trial at pan = 1 look 358 degrees apart to them. This sampler
models the objective with :class:`vpopt.search.gp.SphereGP` on the viewing direction's
unit vector, so pan wraps and neighbourhoods are spherical.

One proposal:

1. While fewer than ``n_startup_trials`` trials are complete, return point
   :func:`proposal_index` (the trial number less earlier retries) of the zone's scrambled
   Sobol sequence (area-uniform on the sphere). Indexing by the trial, not by a counter,
   keeps workers that share a study from proposing the same point.
2. Otherwise every ``explore_every``-th trial (by proposal index) is a *global step*: the point
   of largest latent posterior sd under a GP whose length scale is fixed at
   ``explore_lengthscale`` degrees (signal and noise fitted). Under that model a cap
   with no trial in it is uncertain whatever a broad hill elsewhere says, so these
   points fill the sphere's empty caps at the scale of a narrow optimum. (The first
   release maximised the sd of the fitted model instead; fitted to a broad hill, that
   model is confident everywhere and sent the point to the zone's edge.)
3. The other trials are *local steps*: fit the GP (MAP hyperparameters, a length-scale
   prior admitting 5-10 degree features, learned noise) and maximise the acquisition
   over ``n_candidates`` Sobol points plus trust regions (Gaussian perturbations of 2, 6
   and 15 degrees) around the three best trials by posterior mean and the three best by
   observed value; the winner is refined by a second, tighter round. Acquisitions, on
   the *latent* (noise-free) posterior so a lucky observation is not chased: ``"ucb"``
   (default), ``mean + ucb_beta * sd``; ``"ei"``, expected improvement over the best
   posterior mean at the evaluated points.
4. Both steps condition on trials still running elsewhere (kriging believer: they are
   "observed" at their posterior mean), so concurrent workers spread out.
5. With a screen (``prior``, a :class:`vpopt.search.prior.ScreenPrior`: a multi-fidelity
   study), both steps use the prior-mean model ``a + b s(x) + GP residual``
   (:class:`vpopt.search.prior.PriorMeanGP`) in the GP's place. Without one (the
   default) every proposal is exactly what it was.

Measured in ``benchmarks/bench_search.py`` (``docs/search.md``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from optuna.distributions import BaseDistribution, FloatDistribution
from optuna.samplers import BaseSampler, RandomSampler
from optuna.search_space import IntersectionSearchSpace
from optuna.study import Study
from optuna.trial import FrozenTrial, TrialState
from scipy.stats import norm

from vpopt.search.gp import SphereGP
from vpopt.search.space import PAN, RADIUS, TILT, Zone

ACQUISITIONS = ("ucb", "ei")


def proposal_index(trials: Sequence[FrozenTrial], trial: FrozenTrial) -> int:
    """``trial.number`` less the retries (trials re-queued for a failed one, Optuna's
    ``failed_trial`` system attribute) among ``trials`` numbered before it: the index of
    the proposal an uninterrupted study would have made with this trial. Unique across
    workers, since a retry carries its failed trial's parameters and asks the sampler
    nothing. A retry takes the index of the trial it retries (``failed_trial`` names the
    first of a chain): one killed before its parameters were set asks the sampler again,
    and must get the proposal the killed one would have had, not the next new trial's."""
    root = trial.system_attrs.get("failed_trial")
    if root is not None:
        trial = next((t for t in trials if t.number == root), trial)
    retries = sum(t.number < trial.number and "failed_trial" in t.system_attrs
                  for t in trials)
    return trial.number - retries


class SphereGPSampler(BaseSampler):
    """Optuna sampler for ``theta`` (pan), ``phi`` (tilt) and optionally ``radius``.

    Args:
        seed: base seed. ``None`` draws one from the OS.
        n_startup_trials: complete trials before the GP takes over (space-filling first).
        n_candidates: Sobol candidates per proposal (a power of two is best).
        acquisition: ``"ucb"`` or ``"ei"``.
        ucb_beta: exploration weight of ``"ucb"``.
        explore_every: every k-th trial is a global step (0: never).
        explore_lengthscale: the global step's fixed length scale, degrees of arc.
        prior: a :class:`vpopt.search.prior.ScreenPrior` (a multi-fidelity study's screen)
            or None (the default: the plain GP). :meth:`set_prior` sets it later.

    RNG ownership and call order (as in ``optuna/samplers/_base.py``): per trial Optuna
    calls :meth:`before_trial`, then :meth:`infer_relative_search_space` and, lazily at
    the first suggest of a relative parameter, :meth:`sample_relative` once; parameters
    outside the relative space go through :meth:`sample_independent`; finally
    :meth:`after_trial`. The sampler keeps *no* mutable random state of its own: each
    proposal draws from a fresh generator seeded by ``(seed, proposal_index(...))``, so
    a proposal is a pure function of the seed, that index and the complete trials,
    whatever the call order, the number of workers or a restart in between. The index is
    the trial number less the retries numbered before it: a killed trial's retry takes a
    number without a proposal, and indexing by the bare number would shift every later
    proposal, so a resumed study would leave the uninterrupted one's path (and the run
    records it had already computed) behind. The one stateful RNG is the
    ``RandomSampler(seed)`` that samples parameters other than pan/tilt/radius.
    :meth:`reseed_rng` (called by ``Study.optimize(n_jobs>1)``) draws a new base seed
    from the OS and gives up that determinism.

    The relative space is pan and tilt (the ``FloatDistribution`` named ``theta`` and
    ``phi``, non-log, no step) plus ``radius`` if present. Before any trial is complete
    the intersection search space is empty, so the startup points are also served by
    :meth:`sample_independent`, coordinate by coordinate from the same Sobol point.
    """

    def __init__(self, *, seed: int | None = None, n_startup_trials: int = 10,
                 n_candidates: int = 1024, acquisition: str = "ucb",
                 ucb_beta: float = 3.0, explore_every: int = 4,
                 explore_lengthscale: float = 15.0, prior: Any = None) -> None:
        if acquisition not in ACQUISITIONS:
            raise ValueError(f"acquisition must be one of {ACQUISITIONS}, got {acquisition!r}")
        self._seed = int(np.random.SeedSequence(seed).generate_state(1)[0])
        self._n_startup = int(n_startup_trials)
        self._n_candidates = int(n_candidates)
        self._acquisition = acquisition
        self._beta = float(ucb_beta)
        self._explore_every = int(explore_every)
        self._explore_deg = float(explore_lengthscale)
        self._independent = RandomSampler(seed=self._seed)
        self._space = IntersectionSearchSpace()
        self._prior = prior

    def set_prior(self, prior: Any) -> None:
        """Use ``prior`` (a :class:`vpopt.search.prior.ScreenPrior`, or None) from now on:
        a multi-fidelity study sets it once its screen is mapped, before any trial."""
        self._prior = prior

    def _model(self, zone: Zone, random_state: int, **kwargs: Any) -> Any:
        """An unfitted model: ``SphereGP``, or the prior-mean model with a screen."""
        if self._prior is None:
            return SphereGP(zone, random_state=random_state, **kwargs)
        return self._prior.model(zone, random_state=random_state, **kwargs)

    def reseed_rng(self) -> None:
        self._seed = int(np.random.SeedSequence().generate_state(1)[0])
        self._independent.reseed_rng()

    def infer_relative_search_space(self, study: Study, trial: FrozenTrial
                                    ) -> dict[str, BaseDistribution]:
        space = self._space.calculate(study)
        out = {n: d for n, d in space.items() if n in (PAN, TILT, RADIUS) and _plain(d)}
        return out if PAN in out and TILT in out else {}

    def sample_relative(self, study: Study, trial: FrozenTrial,
                        search_space: dict[str, BaseDistribution]) -> dict[str, Any]:
        if not search_space:
            return {}
        zone = _zone(search_space)
        trials = study.get_trials(deepcopy=False)  # one read of the storage per proposal
        has_space = [t for t in trials if all(n in t.params for n in search_space)]
        complete = [t for t in has_space if t.state == TrialState.COMPLETE]
        index = proposal_index(trials, trial)
        if len(complete) < max(self._n_startup, 1):
            point = zone.qmc_point(index, self._seed)
        else:
            pending = [t for t in has_space
                       if t.state == TrialState.RUNNING and t.number != trial.number]
            point = self._propose(zone, complete, pending, index)
        return _params(point, search_space)

    def sample_independent(self, study: Study, trial: FrozenTrial, param_name: str,
                           param_distribution: BaseDistribution) -> Any:
        if param_name in (PAN, TILT, RADIUS) and _plain(param_distribution):
            # Startup: one coordinate of this trial's Sobol point, consistent across calls.
            lo, hi = param_distribution.low, param_distribution.high
            spans = {PAN: ((lo, hi), (45.0, 46.0), (1.0, 1.0)),
                     TILT: ((0.0, 360.0), (lo, hi), (1.0, 1.0)),
                     RADIUS: ((0.0, 360.0), (45.0, 46.0), (lo, hi))}[param_name]
            index = proposal_index(study.get_trials(deepcopy=False), trial)
            point = Zone(*spans).qmc_point(index, self._seed)
            return float(point[(PAN, TILT, RADIUS).index(param_name)])
        return self._independent.sample_independent(study, trial, param_name,
                                                    param_distribution)

    def _propose(self, zone: Zone, complete: list[FrozenTrial], pending: list[FrozenTrial],
                 number: int) -> np.ndarray:
        rng = np.random.default_rng([self._seed, number])
        x = np.array([_point(t, zone) for t in complete])
        y = np.array([t.value for t in complete], dtype=float)
        running = np.array([_point(t, zone) for t in pending]).reshape(-1, 3)
        k = self._explore_every
        if k > 0 and number % k == k - 1:
            return self._global_step(zone, x, y, running, rng)
        return self._local_step(zone, x, y, running, rng)

    def _global_step(self, zone: Zone, x: np.ndarray, y: np.ndarray, running: np.ndarray,
                     rng: np.random.Generator) -> np.ndarray:
        model = self._model(zone, int(rng.integers(2**31)), n_restarts=0,
                            lengthscale_deg=self._explore_deg).fit(x, y)
        model = model.condition_on(running)
        cands = zone.qmc(self._n_candidates, int(rng.integers(2**31)))
        _, sd = model.predict(cands)
        return cands[int(np.argmax(sd))]

    def _local_step(self, zone: Zone, x: np.ndarray, y: np.ndarray, running: np.ndarray,
                    rng: np.random.Generator) -> np.ndarray:
        model = self._model(zone, int(rng.integers(2**31))).fit(x, y)
        fitted, _ = model.predict(x)
        best = float(fitted.max())
        cands = self._candidates(zone, x, y, fitted, rng)
        model = model.condition_on(running)
        kind = self._acquisition
        first = cands[int(np.argmax(self._score(model, cands, best, kind)))]
        local = self._refinements(zone, first, rng)
        return local[int(np.argmax(self._score(model, local, best, kind)))]

    def _candidates(self, zone: Zone, x: np.ndarray, y: np.ndarray, fitted: np.ndarray,
                    rng: np.random.Generator) -> np.ndarray:
        """Sobol points of the zone plus trust regions (2, 6, 15 degrees) around the best
        three trials by posterior mean (``fitted``) and the best three by observed value:
        a lone high trial on a narrow peak's flank is where the model is most likely wrong.
        """
        top = x[np.unique(np.concatenate([np.argsort(-fitted)[:3], np.argsort(-y)[:3]]))]
        return np.vstack([
            zone.qmc(self._n_candidates, int(rng.integers(2**31))),
            *[zone.perturb(top, s, 32, rng) for s in (2.0, 6.0, 15.0)],
        ])

    @staticmethod
    def _refinements(zone: Zone, first: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``first`` and a second, tighter round of perturbations (1 and 3 degrees) around it."""
        return np.vstack([first[None, :], zone.perturb(first, 1.0, 64, rng),
                          zone.perturb(first, 3.0, 64, rng)])

    def _score(self, model: Any, cands: np.ndarray, best: float, kind: str
               ) -> np.ndarray:
        mean, sd = model.predict(cands)
        if kind == "ucb":
            return mean + self._beta * sd
        z = (mean - best) / sd
        return (mean - best) * norm.cdf(z) + sd * norm.pdf(z)


def _plain(d: BaseDistribution) -> bool:
    return isinstance(d, FloatDistribution) and not d.log and d.step is None


def _zone(space: dict[str, BaseDistribution]) -> Zone:
    pan, tilt = space[PAN], space[TILT]
    r = space.get(RADIUS)
    radius = (r.low, r.high) if r is not None else (1.0, 1.0)
    return Zone((pan.low, pan.high), (tilt.low, tilt.high), radius)


def _point(t: FrozenTrial, zone: Zone) -> list[float]:
    return [t.params[PAN], t.params[TILT], t.params.get(RADIUS, zone.radius[0])]


def _params(point: np.ndarray, space: dict[str, BaseDistribution]) -> dict[str, float]:
    out = {}
    for i, name in enumerate((PAN, TILT, RADIUS)):
        if name in space:
            d = space[name]
            out[name] = float(min(max(point[i], d.low), d.high))
    return out

