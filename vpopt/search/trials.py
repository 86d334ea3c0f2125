"""Moved: this path is :mod:`vpopt.study.trials` now.

Deprecated; it forwards every name there, with a ``DeprecationWarning``, until the
next version.
"""

from vpopt._moved import forward

__getattr__ = forward(__name__, rest="vpopt.study.trials")
