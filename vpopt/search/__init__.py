"""Searching the viewpoint sphere with Optuna (``vpopt study``).

Modules:

- :mod:`~vpopt.search.config`: the study file (``StudyConfig``, ``load_study``).
- :mod:`~vpopt.search.space`: ``SearchSpace`` and the sphere geometry (``Zone``).
- :mod:`~vpopt.search.gp`: ``SphereGP`` and the posterior-mean ``recommend``.
- :mod:`~vpopt.search.sampler`: ``SphereGPSampler`` (an Optuna sampler).
- :mod:`~vpopt.search.factory`: the sampler table ``SAMPLERS``, ``make_sampler``.
- :mod:`~vpopt.search.study`: ``run_study(config) -> StudyResult``.
- :mod:`~vpopt.search.trials`, :mod:`~vpopt.search.concurrent` (several trials at once),
  :mod:`~vpopt.search.storage`, :mod:`~vpopt.search.tables`, :mod:`~vpopt.search.confirm`:
  the parts of a study.

Runs go through :mod:`vpopt.experiment` (the runner, seed list, run records and tables a
study shares with the fixed grid).
- :mod:`~vpopt.objective.synthetic`: objectives with a known optimum, for tests/benchmarks.

Names are imported lazily so that ``vpopt study --help`` does not load Optuna.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "StudyConfig": "config", "load_study": "config", "SearchSpace": "space",
    "SphereGP": "gp", "recommend": "gp", "SphereGPSampler": "sampler",
    "SAMPLERS": "factory", "make_sampler": "factory", "run_study": "study",
    "StudyResult": "study",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'vpopt.search' has no attribute {name!r}")
    return getattr(importlib.import_module(f"vpopt.search.{_EXPORTS[name]}"), name)
