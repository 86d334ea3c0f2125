"""Running a study file (``vpopt study``): the search's trials, then the decision on them.

Search proposes, decision concludes, study runs both; search never imports decision.
This package is the one above both: it reads the study file, runs the trials that
:mod:`vpopt.search` proposes, hands them to :mod:`vpopt.decision` and writes what the
study leaves behind; neither of them imports it.

Modules:

- :mod:`~vpopt.study.config`: the study file (``StudyConfig``, ``load_study``), made of the
  search's tables, the decision's ``[confirm]`` and its own.
- :mod:`~vpopt.study.run`: ``run_study(config) -> StudyResult``, the order of the work,
  and ``finalize``: the decision with the study's provenance, as ``best.json``.
- :mod:`~vpopt.study.trials`, :mod:`~vpopt.study.concurrent` (several trials at once): the
  trial loop.
- :mod:`~vpopt.study.screen` (with :mod:`~vpopt.study.fidelity_checks`): a multi-fidelity
  study's screen stage.
- :mod:`~vpopt.study.tables`: ``runs.csv`` and ``curves.csv`` from the storage.
- :mod:`~vpopt.study.cli` and :mod:`~vpopt.study.status`: ``vpopt study`` and
  ``vpopt status``.

Runs go through :mod:`vpopt.experiment` (the runner, seed list, run records and tables a
study shares with the fixed grid). Names are imported lazily so that ``vpopt study
--help`` does not load Optuna.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {"StudyConfig": "config", "load_study": "config", "run_study": "run",
            "StudyResult": "run"}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'vpopt.study' has no attribute {name!r}")
    return getattr(importlib.import_module(f"vpopt.study.{_EXPORTS[name]}"), name)
