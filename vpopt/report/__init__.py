"""The reports of grids and studies (``vpopt report``): it reads what they wrote.

The grid itself (``vpopt grid``) is :mod:`vpopt.experiment`. Modules:

- :mod:`~vpopt.report.data`: ``load_report(directory) -> ReportData``.
- :mod:`~vpopt.report.analysis`: ``analyse(data) -> Analysis``, every number of a report.
- :mod:`~vpopt.report.paper`: the paper's Table III and its claims (``agreement``).
- :mod:`~vpopt.report.tables`, :mod:`~vpopt.report.document`, :mod:`~vpopt.report.exports`,
  :mod:`~vpopt.report.plots`, :mod:`~vpopt.report.plane`: formats and figures.
- :mod:`~vpopt.report.build`: ``build_report(directory, formats)``.
- :mod:`~vpopt.report.provenance`: budget, seeds, machine and versions of a report.

Names are imported lazily so that ``vpopt grid --help`` loads neither matplotlib nor torch.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "load_report": "data", "ReportData": "data", "analyse": "analysis",
    "Analysis": "analysis", "build_report": "build", "agreement": "paper",
    "PAPER_TABLE3": "paper",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'vpopt.report' has no attribute {name!r}")
    return getattr(importlib.import_module(f"vpopt.report.{_EXPORTS[name]}"), name)
