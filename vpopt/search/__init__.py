"""Proposing viewpoints: the sphere, its Gaussian process and the samplers a study draws from.

Search proposes, decision concludes, study runs both; search never imports decision.
This package holds what proposes the next viewpoint and the model's best guess;
:mod:`vpopt.decision` confirms and decides on those guesses with more seeds (it uses the
GP here), and :mod:`vpopt.study` runs a study file through both. Nothing here imports
either of them (``tests/test_import_arrows.py`` checks it).

Modules:

- :mod:`~vpopt.search.space`: ``SearchSpace`` and the sphere geometry (``Zone``).
- :mod:`~vpopt.search.gp`: ``SphereGP`` and the posterior-mean ``recommend``.
- :mod:`~vpopt.search.prior`: a screen rung as the GP's prior mean (``ScreenPrior``).
- :mod:`~vpopt.search.sampler`: ``SphereGPSampler`` (an Optuna sampler);
  :mod:`~vpopt.search.botorch_sampler` the optional BoTorch one.
- :mod:`~vpopt.search.factory`: the sampler table ``SAMPLERS``, ``make_sampler``.
- :mod:`~vpopt.search.config`: the study file's ``[sampler]`` and ``[storage]`` tables.
- :mod:`~vpopt.search.storage`: where the trials live, and reading them back.
- :mod:`~vpopt.search.simulate`: in-memory studies of a synthetic landscape
  (:mod:`vpopt.objective.synthetic`), for tests and benchmarks.

The other modules of this folder are old paths of modules that moved to
:mod:`vpopt.decision` and :mod:`vpopt.study`; they forward with a ``DeprecationWarning``
until the next version, as do this package's ``StudyConfig``, ``load_study``,
``run_study`` and ``StudyResult``.

Names are imported lazily so that ``vpopt study --help`` does not load Optuna.
"""

from __future__ import annotations

import importlib
from typing import Any

from vpopt._moved import forward

_EXPORTS = {
    "SearchSpace": "space", "SphereGP": "gp", "recommend": "gp",
    "SphereGPSampler": "sampler", "SAMPLERS": "factory", "make_sampler": "factory",
}
_MOVED = forward(__name__, dict.fromkeys(("StudyConfig", "load_study", "run_study",
                                          "StudyResult"), "vpopt.study"))

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        return _MOVED(name)
    return getattr(importlib.import_module(f"vpopt.search.{_EXPORTS[name]}"), name)
