"""f(theta, phi): the viewpoint objective, ``evaluate(viewpoint, seed, budget, runs_dir)``.

``evaluate`` is imported lazily (PEP 562) so that ``vpopt.objective.budget`` and
``vpopt.objective.result`` stay light: the search layer reads them without importing torch.
"""

from __future__ import annotations

from typing import Any

__all__ = ["evaluate"]


def __getattr__(name: str) -> Any:
    if name == "evaluate":
        from vpopt.objective.pipeline import evaluate

        return evaluate
    raise AttributeError(f"module 'vpopt.objective' has no attribute {name!r}")
