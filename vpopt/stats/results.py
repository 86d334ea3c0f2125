"""Result types: ``Interval`` and ``Comparison``, and their JSON/CSV round trips.

Both are plain dataclasses of floats, ints, bools and strings so that ``to_dict`` is
JSON-ready and ``from_dict(to_dict(r)) == r``. For tables, ``to_frame(results)`` flattens
a list of results into one row each (a ``Comparison``'s nested ``difference`` interval
becomes ``difference_*`` columns) and ``from_frame(frame, cls)`` rebuilds them. In a CSV,
``None`` becomes an empty cell and reads back as NaN, which ``from_frame`` turns into
``None`` again; pandas >= 3 parses floats round-trip exactly by default (with pandas 2 pass
``float_precision="round_trip"`` to ``read_csv``).

One non-finite value can occur: ``min_detectable_difference = inf`` for a rank or
permutation test that cannot reach ``p < alpha`` at its sample sizes. Python's ``json``
writes and reads it as ``Infinity``; strict JSON consumers need ``allow_nan`` handling.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, TypeVar

import pandas as pd

T = TypeVar("T", "Interval", "Comparison")


def _missing(value: Any) -> bool:
    """True for ``None`` and for the NaN a CSV or DataFrame puts where ``None`` was."""
    return value is None or (isinstance(value, float) and math.isnan(value))


def _plain(value: Any) -> Any:
    """numpy scalars -> Python scalars, so ``json.dumps`` accepts every field."""
    if hasattr(value, "item") and not isinstance(value, str | bytes):
        return value.item()
    return value


def _require_keys(data: Any, keys: tuple[str, ...], what: str) -> None:
    if not isinstance(data, dict):
        raise ValueError(f"{what}.from_dict needs a dict, got {type(data).__name__}")
    missing = [k for k in keys if k not in data]
    if missing:
        raise ValueError(f"{what}.from_dict: data is missing key(s) {missing}; "
                         f"it has {sorted(data)}")


@dataclass
class Interval:
    """A point estimate with a two-sided confidence interval ``[low, high]``.

    ``method`` is the method actually used (``"percentile"`` after a BCa fallback), ``n``
    the sample size its coverage depends on (the smaller group for a difference), and
    ``warning`` is ``None`` unless something limits trust in the interval: ``n`` below
    the smallest size at which the method's coverage was verified, a BCa fallback, or
    zero spread. Several warnings are joined with ``"; "``.
    """

    estimate: float
    low: float
    high: float
    confidence: float
    method: str
    n: int
    warning: str | None = None

    @property
    def width(self) -> float:
        return self.high - self.low

    def contains(self, value: float) -> bool:
        return self.low <= value <= self.high

    def to_dict(self) -> dict[str, Any]:
        return {k: _plain(v) for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Interval:
        _require_keys(data, ("estimate", "low", "high", "confidence", "method", "n"),
                      "Interval")
        return cls(
            estimate=float(data["estimate"]),
            low=float(data["low"]),
            high=float(data["high"]),
            confidence=float(data["confidence"]),
            method=str(data["method"]),
            n=int(data["n"]),
            warning=None if _missing(data.get("warning")) else str(data["warning"]),
        )


@dataclass
class Comparison:
    """Viewpoint ``a`` against viewpoint ``b``: a test, effect sizes and power.

    ``difference`` is the interval for ``mean(a) - mean(b)`` at confidence ``1 - alpha``.
    ``hedges_g`` (``hedges_g_low``/``hedges_g_high``: the ``1 - alpha`` interval for the
    population standardised difference), ``prob_improvement`` (P(a > b), ties count
    half) and ``cliffs_delta`` are independent-sample effect sizes, also for paired tests.
    ``power`` is the test's power at the observed effect, ``min_detectable_difference``
    the smallest true difference it detects with probability ``power_target`` at these
    sample sizes and spread, and ``underpowered`` is ``power < power_target``.
    ``p_adjusted`` is ``None`` until a multiple-comparison correction fills it.
    """

    a: str
    b: str
    test: str
    statistic: float
    p_value: float
    p_adjusted: float | None
    difference: Interval
    hedges_g: float
    hedges_g_low: float
    hedges_g_high: float
    prob_improvement: float
    cliffs_delta: float
    n_a: int
    n_b: int
    power: float
    min_detectable_difference: float
    underpowered: bool
    alpha: float = 0.05
    power_target: float = 0.8
    note: str | None = None

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}
        d["difference"] = self.difference.to_dict()
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Comparison:
        _require_keys(data, tuple(f.name for f in dataclasses.fields(cls)
                                  if f.default is dataclasses.MISSING), "Comparison")
        kwargs: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            if f.name not in data:
                continue  # fields with defaults may be absent in older files
            kwargs[f.name] = data[f.name]
        kwargs["difference"] = Interval.from_dict(data["difference"])
        for name in ("statistic", "p_value", "hedges_g", "hedges_g_low", "hedges_g_high",
                     "prob_improvement", "cliffs_delta", "power", "min_detectable_difference",
                     "alpha", "power_target"):
            if name in kwargs:
                kwargs[name] = float(kwargs[name])
        for name in ("a", "b", "test"):
            kwargs[name] = str(kwargs[name])
        kwargs["n_a"], kwargs["n_b"] = int(kwargs["n_a"]), int(kwargs["n_b"])
        kwargs["underpowered"] = bool(kwargs["underpowered"])
        p_adj = kwargs.get("p_adjusted")
        kwargs["p_adjusted"] = None if _missing(p_adj) else float(p_adj)
        note = kwargs.get("note")
        kwargs["note"] = None if _missing(note) else str(note)
        return cls(**kwargs)

    def to_record(self) -> dict[str, Any]:
        """A flat dict: ``difference`` becomes ``difference_estimate``, ``difference_low``..."""
        d = self.to_dict()
        for k, v in d.pop("difference").items():
            d[f"difference_{k}"] = v
        return d

    @classmethod
    def from_record(cls, record: dict[str, Any]) -> Comparison:
        d = {k: v for k, v in record.items() if not k.startswith("difference_")}
        d["difference"] = {
            k[len("difference_"):]: v for k, v in record.items() if k.startswith("difference_")
        }
        return cls.from_dict(d)


def to_frame(results: list[Interval] | list[Comparison]) -> pd.DataFrame:
    """One row per result; all results must be of one type. Empty list -> ``ValueError``."""
    results = list(results)
    if not results:
        raise ValueError("to_frame needs at least one result, got an empty list")
    kinds = {type(r) for r in results}
    if len(kinds) != 1 or not kinds <= {Interval, Comparison}:
        raise ValueError(f"to_frame needs results of one type (Interval or Comparison): {kinds}")
    if isinstance(results[0], Comparison):
        return pd.DataFrame([r.to_record() for r in results])
    return pd.DataFrame([r.to_dict() for r in results])


def from_frame(frame: pd.DataFrame, cls: type[T]) -> list[T]:
    """Rebuild ``cls`` results from ``to_frame`` output (or its CSV); extra columns are ignored."""
    if cls is Comparison:
        return [Comparison.from_record(row) for row in frame.to_dict(orient="records")]
    if cls is Interval:
        return [Interval.from_dict(row) for row in frame.to_dict(orient="records")]
    raise ValueError(f"from_frame builds Interval or Comparison, got {cls!r}")
