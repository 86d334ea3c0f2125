"""Moved: this path is :mod:`vpopt.decision.confirm` now.

``finalize`` and ``provenance`` (the study's end, ``best.json``) are
:mod:`vpopt.study.run`'s. Deprecated; it forwards every name there, with a
``DeprecationWarning``, until the next version.
"""

from vpopt._moved import forward

__getattr__ = forward(__name__, {"finalize": "vpopt.study.run",
                                 "provenance": "vpopt.study.run"},
                      rest="vpopt.decision.confirm")
