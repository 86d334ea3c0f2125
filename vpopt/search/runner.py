"""Moved to :mod:`vpopt.experiment.runner` (the runner of studies and grids).

Kept as an alias for scripts that still import ``vpopt.search.runner``.
"""

from vpopt.experiment.runner import machine_info, resolve_objective, run_many, run_one

__all__ = ["machine_info", "resolve_objective", "run_many", "run_one"]
