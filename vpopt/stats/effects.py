"""Point estimates and effect sizes over run scores (1-D samples, one score per seed).

- ``iqm``: rliable's interquartile mean, ``scipy.stats.trim_mean(x, 0.25)`` (the mean of
  the middle 50%; at n = 4 it is the mean of the middle two, i.e. the median).
- ``hedges_g``: the standardised mean difference ``(mean(a) - mean(b)) / s_pooled``
  times the exact small-sample correction ``J(df)`` (an unbiased estimate of the
  population difference delta), with a confidence interval for delta by inverting the
  noncentral t distribution (exact under normality, and asymmetric as it should be).
- ``prob_improvement``: rliable's P(A > B), the mean over all pairs (a_i, b_j) of
  ``1[a > b] + 0.5 * 1[a == b]``.
- ``cliffs_delta``: P(a > b) - P(a < b) over all pairs, = ``2 * prob_improvement - 1``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize, special, stats

from vpopt.stats._checks import as_scores, check_probability
from vpopt.stats.power import nct_cdf


def iqm(scores) -> float:
    """Interquartile mean of ``scores`` (at least one finite value)."""
    return float(stats.trim_mean(as_scores(scores, "scores", min_n=1), 0.25))


def pooled_sd(a, b) -> float:
    """Pooled standard deviation ``sqrt(((na-1) va + (nb-1) vb) / (na + nb - 2))``."""
    x, y = as_scores(a, "a"), as_scores(b, "b")
    df = x.size + y.size - 2
    return math.sqrt(((x.size - 1) * x.var(ddof=1) + (y.size - 1) * y.var(ddof=1)) / df)


def hedges_correction(df: float) -> float:
    """Exact small-sample bias correction ``J(df) = G(df/2) / (sqrt(df/2) G((df-1)/2))``."""
    return math.exp(special.gammaln(df / 2) - special.gammaln((df - 1) / 2)) / math.sqrt(df / 2)


def _standardised(a, b) -> tuple[float, int, int]:
    x, y = as_scores(a, "a"), as_scores(b, "b")
    sp = pooled_sd(x, y)
    if sp == 0:
        raise ValueError("both samples have zero spread: a standardised effect size is undefined")
    return (x.mean() - y.mean()) / sp, x.size, y.size


def hedges_g(a, b) -> float:
    """Hedges' g of ``a`` over ``b`` (positive when ``a`` has the larger mean)."""
    d, na, nb = _standardised(a, b)
    return float(hedges_correction(na + nb - 2) * d)


def _ncp_for(t_obs: float, df: int, target: float) -> float:
    """Noncentrality ``ncp`` with ``nct.cdf(t_obs, df, ncp) == target`` (cdf falls in ncp)."""

    def f(ncp: float) -> float:
        return float(nct_cdf(t_obs, df, ncp)) - target

    lo, hi = t_obs - 10.0, t_obs + 10.0
    for _ in range(60):  # widen the bracket until it straddles the root
        if f(lo) > 0 > f(hi):
            return optimize.brentq(f, lo, hi, xtol=1e-12)
        lo, hi = lo - (hi - lo), hi + (hi - lo)
    raise ValueError(f"could not bracket the Hedges' g interval for t={t_obs}, df={df}")


def hedges_g_interval(a, b, confidence: float = 0.95) -> tuple[float, float, float]:
    """``(g, low, high)``: Hedges' g and a confidence interval for the population delta.

    The observed ``t = d * sqrt(na nb / (na + nb))`` is noncentral t with ``df = na+nb-2``
    and noncentrality ``delta * sqrt(na nb / (na + nb))``; ``[low, high]`` inverts that
    distribution, so it covers delta with probability ``confidence`` under normality.
    (The bounds are not multiplied by J: that would target ``J * delta``, not delta.)
    """
    confidence = check_probability(confidence, "confidence")
    d, na, nb = _standardised(a, b)
    df = na + nb - 2
    scale = math.sqrt(na * nb / (na + nb))
    t_obs = d * scale
    tail = (1 - confidence) / 2
    low = _ncp_for(t_obs, df, 1 - tail) / scale
    high = _ncp_for(t_obs, df, tail) / scale
    return float(hedges_correction(df) * d), float(low), float(high)


def _pair_signs(a, b) -> np.ndarray:
    x, y = as_scores(a, "a", min_n=1), as_scores(b, "b", min_n=1)
    return np.sign(x[:, None] - y[None, :])


def prob_improvement(a, b) -> float:
    """P(A > B) over all pairs, ties counting half (rliable's probability of improvement)."""
    s = _pair_signs(a, b)
    return float(np.mean((s > 0) + 0.5 * (s == 0)))


def cliffs_delta(a, b) -> float:
    """Cliff's delta: P(a > b) - P(a < b) over all pairs, in [-1, 1]."""
    return float(np.mean(_pair_signs(a, b)))
