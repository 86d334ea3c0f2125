"""Power of two-sided t tests, seeds needed for a difference, and detectable differences.

These are planning functions (``compare`` reports the simulated power of the test it
ran, ``vpopt.stats.simpower``). Everything here is the exact noncentral-t power of a
two-sided test at level ``alpha`` (the same model as statsmodels'
``TTestIndPower``/``TTestPower``, computed directly so a search over n is one vectorised
call):

- two independent viewpoints with ``n_a`` and ``n_b`` seeds: pooled-variance t with
  ``df = n_a + n_b - 2`` and noncentrality ``(difference / sd) * sqrt(n_a n_b / (n_a+n_b))``.
  Welch's test has practically the same power when the spreads are similar.
- paired seeds: one-sample t on the per-seed differences, ``sd`` = their spread.

``sd`` is the between-seed standard deviation of a viewpoint's score (from a pilot), so
``seeds_needed(0.37, 0.3)`` answers "how many seeds per viewpoint to tell -3.52 from -3.89
if seeds scatter by 0.3".
"""

from __future__ import annotations

import math

import numpy as np
from scipy import integrate, optimize, stats

from vpopt.stats._checks import (
    check_number,
    check_positive_int,
    check_probability,
    check_sizes,
)

#: seeds_needed gives up beyond this many seeds per viewpoint (a difference this small
#: relative to the spread is not worth chasing with more runs).
MAX_SEEDS = 1_000_000


def _nct_quad(x: float, df: float, ncp: float, upper: bool) -> float:
    """P(T <= x) (or P(T > x)) for T ~ nct(df, ncp) by quadrature over the chi-square.

    T = (Z + ncp) / sqrt(V / df), so P(T <= x) = E[Phi(x sqrt(V / df) - ncp)]; integrating
    over the chi-square quantile u in (0, 1) keeps the integrand bounded and smooth.
    """
    tail = stats.norm.sf if upper else stats.norm.cdf

    def integrand(u: float) -> float:
        return float(tail(x * math.sqrt(stats.chi2.ppf(u, df) / df) - ncp))

    return float(integrate.quad(integrand, 0.0, 1.0, epsabs=1e-12, limit=200)[0])


def _nct(x, df, ncp, upper: bool):
    fn = stats.nct.sf if upper else stats.nct.cdf
    out = np.asarray(fn(x, df, ncp), dtype=float)
    bad = np.isnan(out)
    if bad.any():
        x, df, ncp = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, df, ncp)))
        out = out.copy()
        for i in np.ndindex(out.shape):  # rare entries: a loop is fine
            if bad[i]:
                out[i] = _nct_quad(float(x[i]), float(df[i]), float(ncp[i]), upper)
    return out


def nct_cdf(x, df, ncp):
    """``scipy.stats.nct.cdf`` with its NaNs replaced by quadrature.

    scipy 1.17 (Boost) returns NaN far in the tails, e.g. ``nct.cdf(-3.18, 3, 8)`` whose
    true value is ~1e-9; those entries are recomputed so power and root finding stay defined.
    """
    return _nct(x, df, ncp, upper=False)


def nct_sf(x, df, ncp):
    """``scipy.stats.nct.sf`` with its NaNs replaced by quadrature, like ``nct_cdf``."""
    return _nct(x, df, ncp, upper=True)


def _two_sided_power(ncp, df, alpha: float):
    crit = stats.t.isf(alpha / 2, df)
    return nct_sf(crit, df, ncp) + nct_cdf(-crit, df, ncp)


def power_two_sample(effect_size: float, n_a, n_b=None, alpha: float = 0.05):
    """Power of the two-sided two-sample t test at standardised difference ``effect_size``.

    ``n_a``/``n_b`` may be arrays (broadcast); ``n_b`` defaults to ``n_a``.
    """
    alpha = check_probability(alpha, "alpha")
    effect = check_number(effect_size, "effect_size")
    n_a = check_sizes(n_a, "n_a")
    n_b = n_a if n_b is None else check_sizes(n_b, "n_b")
    ncp = abs(effect) * np.sqrt(n_a * n_b / (n_a + n_b))
    out = _two_sided_power(ncp, n_a + n_b - 2, alpha)
    return float(out) if np.ndim(out) == 0 else out


def power_paired(effect_size: float, n, alpha: float = 0.05):
    """Power of the two-sided paired t test; ``effect_size`` = mean / sd of the differences."""
    alpha = check_probability(alpha, "alpha")
    effect = check_number(effect_size, "effect_size")
    n = check_sizes(n, "n")
    out = _two_sided_power(abs(effect) * np.sqrt(n), n - 1, alpha)
    return float(out) if np.ndim(out) == 0 else out


def seeds_needed(difference: float, sd: float, alpha: float = 0.05, power: float = 0.8,
                 paired: bool = False) -> int:
    """Seeds per viewpoint for a two-sided test to detect ``difference`` with ``power``.

    The smallest n (>= 2) whose power is at least ``power``; Cohen's (1988) table gives
    64 per group for a standardised difference of 0.5 at alpha 0.05 and power 0.8. An
    answer of 2 or 3 is the pooled-t arithmetic; Welch's interval is verified from n = 4
    (``VERIFIED_MIN_N``), so plan for at least 4 seeds regardless.
    ``paired=True`` plans a paired design (``sd`` is then the spread of the differences).
    """
    effect = abs(check_number(difference, "difference"))
    if effect == 0:
        raise ValueError(f"difference must be non-zero, got {difference!r}")
    effect /= check_number(sd, "sd", positive=True)
    alpha, power = check_probability(alpha, "alpha"), check_probability(power, "power")
    if power <= alpha:
        return 2  # any test has power >= alpha
    fn = power_paired if paired else power_two_sample

    def enough(n: int) -> bool:
        return bool(fn(effect, n, alpha=alpha) >= power)

    # Power rises with n, so double then bisect: O(log n) power evaluations. (A scan over
    # every n was seconds per call where scipy's nct needs the quadrature fallback.)
    lo, hi = 1, 2
    while not enough(hi):
        lo, hi = hi, hi * 2
        if hi > MAX_SEEDS:
            raise ValueError(
                f"more than {MAX_SEEDS} seeds per viewpoint needed for difference={difference} "
                f"with sd={sd}; the difference is negligible relative to the spread"
            )
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if enough(mid) else (mid, hi)
    return hi


def min_detectable_difference(n: int, sd: float, alpha: float = 0.05, power: float = 0.8,
                              n_b: int | None = None, paired: bool = False) -> float:
    """Smallest true difference detected with probability ``power`` at ``n`` seeds each.

    ``n_b`` gives the second viewpoint a different number of seeds; ``paired=True`` uses
    the paired test with ``n`` pairs (``sd`` = spread of the differences). In units of
    ``sd``: multiply a standardised answer by the between-seed standard deviation.
    """
    n = check_positive_int(n, "n", minimum=2)
    n_b = n if n_b is None else check_positive_int(n_b, "n_b", minimum=2)
    sd = check_number(sd, "sd", positive=True)
    alpha, power = check_probability(alpha, "alpha"), check_probability(power, "power")
    if power <= alpha:
        return 0.0

    def gap(d: float) -> float:
        got = power_paired(d, n, alpha) if paired else power_two_sample(d, n, n_b, alpha)
        return got - power

    hi = 1.0
    while gap(hi) < 0:  # power rises to 1 with the effect; double until it passes
        hi *= 2
    return float(optimize.brentq(gap, 0.0, hi, xtol=1e-10) * sd)
