"""Moved: this path is :mod:`vpopt.study.tables` now.

``CONFIRM_PREFIX`` and ``confirm_key`` are :mod:`vpopt.decision.confirm`'s, ``CHECK_PREFIX``
:mod:`vpopt.decision.map_checks`'. Deprecated; it forwards every name there, with a
``DeprecationWarning``, until the next version.
"""

from vpopt._moved import forward

__getattr__ = forward(__name__, {"CONFIRM_PREFIX": "vpopt.decision.confirm",
                                 "confirm_key": "vpopt.decision.confirm",
                                 "CHECK_PREFIX": "vpopt.decision.map_checks"},
                      rest="vpopt.study.tables")
