"""The sampler table: every search strategy a study file may name.

``SAMPLERS`` maps a name to ``(factory, summary)``; a factory takes the study's
:class:`~vpopt.search.config.SamplerConfig`, its :class:`~vpopt.search.space.SearchSpace`
and an integer seed (derived from the study's root seed) and returns an Optuna sampler.
Only ``sphere-gp`` knows that pan is periodic; the others are kept for comparison
(``benchmarks/bench_search.py``) and for the paper's fixed grid.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING

import optuna

from vpopt.search.sampler import SphereGPSampler
from vpopt.search.space import PAN, RADIUS, TILT, SearchSpace

if TYPE_CHECKING:
    from vpopt.search.config import SamplerConfig

Factory = Callable[["SamplerConfig", SearchSpace, int], optuna.samplers.BaseSampler]


def _sphere(cfg: SamplerConfig, space: SearchSpace, seed: int) -> optuna.samplers.BaseSampler:
    return SphereGPSampler(seed=seed, n_startup_trials=cfg.n_startup_trials,
                           n_candidates=cfg.n_candidates, acquisition=cfg.acquisition,
                           ucb_beta=cfg.ucb_beta, explore_every=cfg.explore_every,
                           explore_lengthscale=cfg.explore_lengthscale)


def _botorch(cfg: SamplerConfig, space: SearchSpace, seed: int
             ) -> optuna.samplers.BaseSampler:
    # Imported here: BoTorch is optional, and only this sampler needs it.
    from vpopt.search.botorch_sampler import SphereBoTorchSampler

    return SphereBoTorchSampler(seed=seed, n_startup_trials=cfg.n_startup_trials,
                                n_candidates=cfg.n_candidates,
                                explore_every=cfg.explore_every)


def _tpe(cfg: SamplerConfig, space: SearchSpace, seed: int) -> optuna.samplers.BaseSampler:
    return optuna.samplers.TPESampler(seed=seed, n_startup_trials=cfg.n_startup_trials)


def _gp(cfg: SamplerConfig, space: SearchSpace, seed: int) -> optuna.samplers.BaseSampler:
    # Optuna's GP (needs torch, imported by Optuna itself): pan is a line segment to it.
    return optuna.samplers.GPSampler(seed=seed, n_startup_trials=cfg.n_startup_trials)


def _qmc(cfg: SamplerConfig, space: SearchSpace, seed: int) -> optuna.samplers.BaseSampler:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return optuna.samplers.QMCSampler(qmc_type="sobol", scramble=True, seed=seed,
                                          warn_asynchronous_seeding=False)


def _random(cfg: SamplerConfig, space: SearchSpace, seed: int) -> optuna.samplers.BaseSampler:
    return optuna.samplers.RandomSampler(seed=seed)


def grid_values(space: SearchSpace) -> dict[str, list[float]]:
    """The paper's six viewpoints as a product grid in the space's coordinates.

    Raises ``ValueError`` if one of them lies outside the search space (GridSampler
    cannot suggest a value outside its distribution).
    """
    params = []
    for label, vp in space.paper_points():
        p = space.params(vp)
        if p is None:
            raise ValueError(
                f"sampler 'grid': paper viewpoint {label} ({vp.label()}) is outside the "
                f"search space pan={list(space.pan)} tilt={list(space.tilt)}")
        params.append(p)
    grid = {PAN: sorted({p[PAN] for p in params}), TILT: sorted({p[TILT] for p in params})}
    if RADIUS in params[0]:
        grid[RADIUS] = [params[0][RADIUS]]
    return grid


def _grid(cfg: SamplerConfig, space: SearchSpace, seed: int) -> optuna.samplers.BaseSampler:
    return optuna.samplers.GridSampler(grid_values(space), seed=seed)


#: name -> (factory, one-line summary)
SAMPLERS: dict[str, tuple[Factory, str]] = {
    "sphere-gp": (_sphere, "GP on the viewing direction's unit vector (pan wraps); default"),
    "sphere-botorch": (_botorch, "sphere-gp's scheme with BoTorch's GP, qLogNEI and "
                                 "Thompson global steps (needs botorch)"),
    "tpe": (_tpe, "Optuna's TPE (pan is a line)"),
    "gp": (_gp, "Optuna's GPSampler (pan is a line; uses torch)"),
    "qmc": (_qmc, "scrambled Sobol points in (pan, tilt)"),
    "random": (_random, "uniform random (pan, tilt)"),
    "grid": (_grid, "the paper's six viewpoints (Table I)"),
}


def make_sampler(cfg: SamplerConfig, space: SearchSpace, seed: int
                 ) -> optuna.samplers.BaseSampler:
    """The sampler ``cfg.name`` seeded with ``seed``; ``ValueError`` for an unknown name."""
    if cfg.name not in SAMPLERS:
        raise ValueError(f"unknown sampler {cfg.name!r}; allowed: {', '.join(SAMPLERS)}")
    return SAMPLERS[cfg.name][0](cfg, space, seed)
