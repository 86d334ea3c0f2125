"""Old import paths of names that moved: they keep working until the next version.

A module that lost names sets ``__getattr__ = forward(__name__, ...)``: reading a moved
name there gives the very object from its new module, with a ``DeprecationWarning`` that
names the new place. Only the names given (or, with ``rest``, every other public or
private name the new module has) are forwarded; anything else is an ``AttributeError``
as usual. The new module is imported only when a moved name is read, so an old path
costs nothing until it is used, and its module imports nothing above it.
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable
from typing import Any


def forward(old: str, names: dict[str, str] | None = None, *, rest: str | None = None
            ) -> Callable[[str], Any]:
    """A module ``__getattr__`` for module ``old``: ``names`` maps a moved name to its new
    module; ``rest`` is the new module of every other name (a module moved whole)."""
    table = dict(names or {})

    def __getattr__(name: str) -> Any:
        where = table.get(name, None if name.startswith("__") else rest)
        module = importlib.import_module(where) if where is not None else None
        if module is None or not hasattr(module, name):
            raise AttributeError(f"module {old!r} has no attribute {name!r}")
        warnings.warn(f"{old}.{name} has moved to {where}.{name}; import it from there "
                      "(the old path goes in the next version)", DeprecationWarning,
                      stacklevel=2)
        return getattr(module, name)

    return __getattr__
