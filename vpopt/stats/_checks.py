"""Input checks shared by the stats modules: scores, probabilities and random generators.

Every public function validates here first so that bad input (NaN, too few runs, an
out-of-range alpha) becomes a ``ValueError`` that names the problem instead of a NaN
estimate further down.
"""

from __future__ import annotations

from typing import Any

import numpy as np

RngLike = np.random.Generator | int | np.integer | None


def as_generator(rng: RngLike) -> np.random.Generator:
    """A ``numpy.random.Generator`` for ``rng`` (a Generator, a seed, or ``None``).

    ``None`` gives a freshly seeded Generator, never the global ``np.random`` state: scipy
    falls back to the global ``RandomState`` when it is handed ``None``, so callers always
    pass the Generator returned here on to scipy.
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or isinstance(rng, int | np.integer):
        if rng is not None and int(rng) < 0:
            raise ValueError(f"rng seed must be a non-negative integer, got {rng!r}")
        return np.random.default_rng(rng)
    raise ValueError(
        f"rng must be a numpy.random.Generator, an int seed or None, got {type(rng).__name__}"
    )


def _is_plain_number(v: Any) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(
        v, bool | np.bool_)


def as_scores(values: Any, name: str = "scores", min_n: int = 2) -> np.ndarray:
    """``values`` as a 1-D float array of at least ``min_n`` finite numbers.

    Accepts lists, tuples, numpy arrays and pandas Series of real numbers. Raises
    ``ValueError`` naming ``name`` for an empty input, fewer than ``min_n`` values,
    NaN/infinite values, strings (even numeric ones) or booleans, a multi-dimensional
    array (an aggregate is not a sample), or values whose mean or spread overflows.
    """
    raw = np.asarray(values, dtype=object if isinstance(values, list | tuple) else None)
    if raw.dtype.kind == "b" or (raw.dtype.kind not in "iuf" and not all(
            _is_plain_number(v) for v in raw.ravel())):
        raise ValueError(f"{name} must be real numbers (not strings or booleans), "
                         f"got {values!r:.80}")
    x = raw.astype(float)
    if x.ndim != 1:
        raise ValueError(f"{name} must be a 1-D sample of run scores, got shape {x.shape}")
    if x.size == 0:
        raise ValueError(f"{name} is empty: need at least {min_n} runs")
    bad = ~np.isfinite(x)
    if bad.any():
        where = np.flatnonzero(bad)[:5].tolist()
        raise ValueError(f"{name} contains {int(bad.sum())} NaN/infinite value(s) at {where}")
    if x.size < min_n:
        raise ValueError(
            f"{name} has {x.size} run(s); at least {min_n} are needed "
            "(a spread cannot be estimated from one run)"
        )
    with np.errstate(over="ignore", invalid="ignore"):
        moments_ok = np.isfinite(x.mean()) and np.isfinite(np.mean((x - x.mean()) ** 2))
    if not moments_ok:
        raise ValueError(f"{name} overflows: mean or spread of {values!r:.60} is not finite "
                         "in float64 (rescale the scores)")
    return x


def check_number(value: Any, name: str, positive: bool = False) -> float:
    """``value`` as a finite float (``> 0`` if ``positive``), else ``ValueError`` naming it."""
    if not _is_plain_number(value) and not (isinstance(value, np.ndarray) and value.ndim == 0
                                            and value.dtype.kind in "iuf"):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if not np.isfinite(v) or (positive and v <= 0):
        kind = "a positive finite" if positive else "a finite"
        raise ValueError(f"{name} must be {kind} number, got {value!r}")
    return v


def check_sizes(value: Any, name: str, minimum: int = 2) -> np.ndarray:
    """Run counts (an int or an array of ints) ``>= minimum`` as a float array."""
    arr = np.asarray(value, dtype=object)
    flat = arr.ravel()
    if flat.size == 0 or not all(
            _is_plain_number(v) and float(v).is_integer() for v in flat):
        raise ValueError(f"{name} must be whole numbers of runs, got {value!r}")
    out = arr.astype(float)
    if np.any(out < minimum):
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    return out


def check_probability(value: float, name: str) -> float:
    """``value`` as a float strictly between 0 and 1, else ``ValueError``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in (0, 1), got {value!r}") from None
    if not 0.0 < v < 1.0:
        raise ValueError(f"{name} must be in (0, 1), got {value!r}")
    return v


def check_positive_int(value: Any, name: str, minimum: int = 1) -> int:
    """``value`` as an int ``>= minimum``, else ``ValueError``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if int(value) < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    return int(value)


def check_choice(value: str, choices: tuple[str, ...], name: str) -> str:
    """``value`` lower-cased if it is one of ``choices``, else ``ValueError`` listing them."""
    v = str(value).lower()
    if v not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")
    return v
