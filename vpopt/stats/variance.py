"""How much of a score's variance the viewpoint explains: one-way random-effects ANOVA.

Layout: ``groups``, a sequence of 1-d arrays, one per viewpoint, each holding that
viewpoint's run scores (one per seed; groups may differ in size, each needs >= 2 runs).

``variance_share(groups, confidence)`` returns the intraclass correlation ICC(1) of the
one-way random-effects model ``y_ij = mu + a_i + e_ij`` (Shrout & Fleiss 1979, case 1)::

    MSB = sum_i n_i (ybar_i - ybar)^2 / (k - 1)      MSW = sum_ij (y_ij - ybar_i)^2 / (N - k)
    ICC = (MSB - MSW) / (MSB + (n0 - 1) MSW)         n0 = (N - sum_i n_i^2 / N) / (k - 1)

(``n0`` is the usual size for unequal groups; equal groups give ``n0 = n``). The F test of
"all viewpoints are equal" is ``F = MSB / MSW`` on ``(k - 1, N - k)`` degrees of freedom,
the same statistic and p-value as ``scipy.stats.f_oneway``; the interval is the exact one
for balanced groups (McGraw & Wong 1996, case 1)::

    F_L = F / F_{1-a/2}(k-1, N-k),  F_U = F * F_{1-a/2}(N-k, k-1)
    ICC_L = (F_L - 1) / (F_L + n0 - 1),   ICC_U = (F_U - 1) / (F_U + n0 - 1)

The point estimate can be negative (the viewpoint means agree better than seed noise
predicts); the share reported to users is ``max(ICC, 0)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy import stats

from vpopt.stats._checks import check_probability


@dataclass(frozen=True)
class VarianceShare:
    """ICC(1) with its interval, and the F test that all group means are equal."""

    icc: float
    low: float
    high: float
    confidence: float
    f: float
    p_value: float
    df_between: int
    df_within: int
    within_sd: float
    between_sd: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _groups(groups: Sequence[Any]) -> list[np.ndarray]:
    out = []
    for i, g in enumerate(groups):
        arr = np.asarray(g, dtype=float).ravel()
        if arr.size < 2:
            raise ValueError(f"groups[{i}] has {arr.size} value(s); each needs at least 2")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"groups[{i}] holds non-finite values: {arr[~np.isfinite(arr)]}")
        out.append(arr)
    if len(out) < 2:
        raise ValueError(f"need at least 2 groups (viewpoints), got {len(out)}")
    return out


def variance_share(groups: Sequence[Any], confidence: float = 0.95) -> VarianceShare:
    """ICC(1), its interval and the F test for ``groups``; see the module doc."""
    confidence = check_probability(confidence, "confidence")
    gs = _groups(groups)
    n_i = np.array([g.size for g in gs], dtype=float)
    k, n_total = len(gs), float(n_i.sum())
    grand = float(np.concatenate(gs).mean())
    means = np.array([g.mean() for g in gs])
    ssb = float((n_i * (means - grand) ** 2).sum())
    ssw = float(sum(((g - g.mean()) ** 2).sum() for g in gs))
    df_b, df_w = k - 1, int(n_total - k)
    msb, msw = ssb / df_b, ssw / df_w
    n0 = (n_total - float((n_i ** 2).sum()) / n_total) / df_b
    if msw == 0.0:
        raise ValueError("every group has zero spread: the F test and ICC are undefined")
    f = msb / msw
    icc = (msb - msw) / (msb + (n0 - 1.0) * msw)
    q = 1.0 - (1.0 - confidence) / 2.0
    f_low = f / stats.f.ppf(q, df_b, df_w)
    f_high = f * stats.f.ppf(q, df_w, df_b)
    return VarianceShare(
        icc=float(icc), low=float((f_low - 1.0) / (f_low + n0 - 1.0)),
        high=float((f_high - 1.0) / (f_high + n0 - 1.0)), confidence=confidence,
        f=float(f), p_value=float(stats.f.sf(f, df_b, df_w)), df_between=df_b,
        df_within=df_w, within_sd=float(np.sqrt(msw)),
        between_sd=float(np.sqrt(max((msb - msw) / n0, 0.0))),
    )
