"""Confidence intervals for a viewpoint's mean score and for the difference of two viewpoints.

Layout: ``scores`` (and ``a``, ``b``) are 1-D samples with one score per run (seed), never
aggregates. Methods:

- ``"bootstrap-t"`` (the defaults): studentized bootstrap (``vpopt.stats.bootstrap_t``).
  For a mean, the equal-tailed interval: it keeps 95% coverage on Gaussian data and
  93% on skewed (lognormal, skewness 3.3) data at n = 4 to 16, where the t interval
  covers 87 to 89%. For a difference, the hull of the equal-tailed and symmetric
  intervals, the interval of the default test of ``compare`` (conservative: 97 to 98%
  on Gaussian data at n = 4). Below n = 4 runs (per viewpoint) it falls back to
  ``"t"``/``"welch"`` and says so in ``warning``; skewed samples get a warning too.
- ``"t"`` (means) and ``"welch"`` (differences): Student t and Welch-Satterthwaite
  intervals, exact (t) or nearly so (Welch) on Gaussian data from n = 2 (t) and n = 4
  (Welch), but they under-cover on skewed scores.
- ``"bca"`` and ``"percentile"``: bootstrap intervals from ``scipy.stats.bootstrap``. They
  under-cover at the sample sizes vpopt can afford (about 80% for a nominal 95% at n = 4,
  reaching 92.5% only at n = 32 for a mean and n = 16 per group for a difference);
  a BCa interval that scipy cannot compute (constant data, a degenerate jackknife) falls
  back to the percentile interval of the same resamples and says so in ``warning``.
- ``"paired"`` (differences only): the bootstrap-t hull interval of the per-seed
  differences ``a - b``; ``"paired-t"``: their t-interval.

Every ``Interval`` records the method used and warns when ``n`` is below
``VERIFIED_MIN_N[method]``, the smallest n at which that method's coverage was verified.
The ``*_bounds`` functions are the vectorised cores (last axis = runs) shared with
``vpopt.stats.calibration``, so the coverage that is measured is the coverage of this code.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from scipy import stats

from vpopt.stats._checks import (
    RngLike,
    as_generator,
    as_scores,
    check_choice,
    check_positive_int,
    check_probability,
)
from vpopt.stats.bootstrap_t import bootstrap_t
from vpopt.stats.choices import DEFAULT_INTERVAL, DIFFERENCE_METHODS, MEAN_METHODS
from vpopt.stats.results import Interval

#: Fewest runs (per viewpoint) for a bootstrap-t interval; below it the t/Welch interval
#: is used: with 3 runs 1 resample in 9 has zero spread and an infinite t.
BOOTSTRAP_T_MIN_N = 4
#: Sample skewness (adjusted Fisher-Pearson, |G1|) from which an interval or test warns.
SKEW_WARNING = 1.0

#: Coverage counts as verified when the measured coverage on Gaussian data is within this
#: many probability points of the nominal 95% (2,000 simulated data sets per cell).
COVERAGE_TOLERANCE = 0.025

#: Smallest n (runs per viewpoint; per group for differences) at which each method's
#: coverage of a nominal 95% interval was measured within COVERAGE_TOLERANCE on Gaussian
#: data, at every measured n from there up (n = 2, 4, 8, 16, 32), by
#: ``python benchmarks/stats_calibration.py`` (table in docs/statistics.md). The t
#: interval is exact under normality; Welch over-covers at n = 2 (97.5%, the
#: Satterthwaite df is conservative there), so it is verified from n = 4. ``paired-t`` is
#: the one-sample t-interval of the per-seed differences, so the ``t`` row applies to it;
#: ``dunnett`` is verified through its family-wise error under the global null
#: (1 - simultaneous coverage), measured at n = 2, 4, 8.
#: ``bootstrap-t`` is verified from n = 4 for the mean and (conservatively, coverage at
#: or above nominal) for a difference; ``paired`` is the bootstrap-t of the differences.
VERIFIED_MIN_N: dict[str, dict[str, int]] = {
    "mean": {"bootstrap-t": 4, "t": 2, "bca": 32, "percentile": 32},
    "difference": {"bootstrap-t": 4, "paired": 4, "welch": 4, "paired-t": 2, "bca": 16,
                   "percentile": 16, "dunnett": 2},
}

BCA_FALLBACK_WARNING = "bca degenerate, fell back to percentile"


def coverage_warning(method: str, n: int, kind: str = "mean") -> str | None:
    """The warning a ``kind`` (``"mean"``/``"difference"``) interval carries at ``n``, or None."""
    need = VERIFIED_MIN_N[kind].get(method)
    if need is None:
        return f"coverage of {method!r} ({kind}) has not been verified at any n"
    if n < need:
        return f"n={n} below {need}, the smallest n at which {method!r} coverage was verified"
    return None


def join_warnings(*parts: str | None) -> str | None:
    """``"; "``-joined non-empty warnings, or ``None`` when there are none."""
    kept = [p for p in parts if p]
    return "; ".join(kept) if kept else None


# --- vectorised cores: the last axis holds the runs, leading axes are independent batches


def t_bounds(x: np.ndarray, confidence: float = 0.95):
    """Student t interval of the mean along the last axis: ``(mean, low, high)``."""
    x = np.asarray(x, dtype=float)
    n = x.shape[-1]
    mean = x.mean(axis=-1)
    half = stats.t.ppf(0.5 + confidence / 2, n - 1) * x.std(axis=-1, ddof=1) / np.sqrt(n)
    return mean, mean - half, mean + half


def welch_bounds(a: np.ndarray, b: np.ndarray, confidence: float = 0.95):
    """Welch interval of ``mean(a) - mean(b)`` along the last axis: ``(diff, low, high)``.

    Where both samples have zero spread the interval collapses to the point estimate (the
    Welch-Satterthwaite df is 0/0 there, and any finite df gives a zero half-width).
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    na, nb = a.shape[-1], b.shape[-1]
    va = a.var(axis=-1, ddof=1) / na
    vb = b.var(axis=-1, ddof=1) / nb
    diff = a.mean(axis=-1) - b.mean(axis=-1)
    se2 = va + vb
    denom = va**2 / (na - 1) + vb**2 / (nb - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        df = np.where(denom > 0, se2**2 / np.where(denom > 0, denom, 1.0), na + nb - 2)
    half = stats.t.ppf(0.5 + confidence / 2, df) * np.sqrt(se2)
    return diff, diff - half, diff + half


def _mean_stat(x, axis=-1):
    return np.mean(x, axis=axis)


def _diff_stat(a, b, axis=-1):
    return np.mean(a, axis=axis) - np.mean(b, axis=axis)


def bootstrap_bounds(
    samples: Sequence[np.ndarray],
    method: str,
    confidence: float,
    rng: np.random.Generator,
    n_resamples: int,
):
    """Bootstrap interval of the mean (one sample) or mean difference (two samples).

    Returns ``(low, high, fell_back)``; ``fell_back`` marks batches where BCa was not
    finite and the percentile interval of the same bootstrap distribution was used.
    """
    stat = _mean_stat if len(samples) == 1 else _diff_stat
    kw = dict(vectorized=True, axis=-1, confidence_level=confidence)
    with warnings.catch_warnings():
        # Degenerate BCa shows up as NaN bounds (handled below) plus a warning; the
        # result's ``warning`` field is where vpopt reports it.
        warnings.simplefilter("ignore")
        res = stats.bootstrap(tuple(samples), stat, n_resamples=n_resamples, method=method,
                              rng=rng, **kw)
        low, high = (np.asarray(v, dtype=float) for v in res.confidence_interval)
        fell_back = ~(np.isfinite(low) & np.isfinite(high))
        if method.lower() == "bca" and fell_back.any():
            # n_resamples=0 reuses the existing bootstrap distribution: no new draws.
            pct = stats.bootstrap(tuple(samples), stat, n_resamples=0, method="percentile",
                                  bootstrap_result=res, rng=rng, **kw)
            p_low, p_high = (np.asarray(v, dtype=float) for v in pct.confidence_interval)
            low, high = np.where(fell_back, p_low, low), np.where(fell_back, p_high, high)
    return low, high, fell_back


def skewness(x: np.ndarray) -> float:
    """Adjusted Fisher-Pearson sample skewness G1 (0 for zero spread; needs n >= 3)."""
    n = x.size
    m2 = np.mean((x - x.mean()) ** 2)
    if n < 3 or m2 == 0:
        return 0.0
    g1 = np.mean((x - x.mean()) ** 3) / m2**1.5
    return float(g1 * np.sqrt(n * (n - 1)) / (n - 2))


def skew_warning(samples: dict[str, np.ndarray], what: str) -> str | None:
    """A plain-words warning when any sample looks skewed (|G1| >= ``SKEW_WARNING``)."""
    skewed = {k: skewness(v) for k, v in samples.items()}
    skewed = {k: g for k, g in skewed.items() if abs(g) >= SKEW_WARNING}
    if not skewed:
        return None
    if list(skewed) == ["scores"]:  # one sample: naming it "scores" would say nothing
        where = f" (skewness {skewed['scores']:+.1f})"
    else:
        where = " in " + ", ".join(f"{k} (skewness {g:+.1f})" for k, g in skewed.items())
    return (f"skewed scores{where}: a few runs lie far from the rest, and with this few "
            f"runs {what}")


_MEAN_SKEW = "the interval may miss the mean more often than promised (measured 93% for 95%)"
_DIFF_SKEW = ("the interval may miss the true difference more often than promised "
              "(measured down to 93% for 95%)")


def _small_n_fallback(n: int, method: str) -> str:
    return (f"n={n} is below {BOOTSTRAP_T_MIN_N}, too few runs for bootstrap-t: "
            f"the {method} interval was used, which does not hold up under skewed scores")


# --- public, validated single-sample API


def mean_interval(
    scores,
    method: str = DEFAULT_INTERVAL,
    confidence: float = 0.95,
    rng: RngLike = None,
    n_resamples: int = 9999,
) -> Interval:
    """Confidence interval for the mean of one viewpoint's run scores.

    ``method`` is ``"bootstrap-t"`` (default; ``"t"`` below 4 runs), ``"t"``, ``"bca"``
    or ``"percentile"``; ``rng`` seeds the resampling (a Generator is used as is, and the
    global numpy RNG is never touched). Raises ``ValueError`` for NaN scores, fewer than
    two runs or an unknown method.
    """
    method = check_choice(method, MEAN_METHODS, "method")
    confidence = check_probability(confidence, "confidence")
    x = as_scores(scores, "scores")
    n_resamples = check_positive_int(n_resamples, "n_resamples")
    n = x.size
    zero_spread = "all scores are equal: zero-width interval" if np.ptp(x) == 0 else None
    notes: list[str | None] = []
    if method == "bootstrap-t" and n < BOOTSTRAP_T_MIN_N:
        method = "t"
        notes.append(_small_n_fallback(n, "t"))
    if method == "t":
        est, low, high = t_bounds(x, confidence)
        used = "t"
    elif method == "bootstrap-t":
        r = bootstrap_t(x, None, confidence, as_generator(rng), n_resamples, rule="equal")
        est, low, high, used = r.estimate, r.low, r.high, "bootstrap-t"
        notes.append(skew_warning({"scores": x}, _MEAN_SKEW))
    else:
        low, high, fell = bootstrap_bounds([x], method, confidence, as_generator(rng),
                                           n_resamples)
        est = x.mean()
        used = "percentile" if fell else method
        notes.append(BCA_FALLBACK_WARNING if fell else None)
    return Interval(
        estimate=float(est), low=float(low), high=float(high), confidence=confidence,
        method=used, n=n,
        warning=join_warnings(coverage_warning(used, n), *notes, zero_spread),
    )


def _paired_interval(x, y, method, confidence, rng, n_resamples) -> Interval:
    if x.size != y.size:
        raise ValueError(f"{method} needs one b per a, got {x.size} and {y.size} runs")
    d = x - y
    notes: list[str | None] = []
    if method == "paired" and d.size < BOOTSTRAP_T_MIN_N:
        method = "paired-t"
        notes.append(_small_n_fallback(d.size, "paired-t"))
    if method == "paired-t":
        est, low, high = t_bounds(d, confidence)
    else:
        r = bootstrap_t(d, None, confidence, as_generator(rng), n_resamples, rule="hull")
        est, low, high = r.estimate, r.low, r.high
        notes.append(skew_warning({"a - b": d}, _DIFF_SKEW))
    return Interval(float(est), float(low), float(high), confidence, method, d.size,
                    join_warnings(coverage_warning(method, d.size, "difference"), *notes,
                                  _zero_spread(d)))


def difference_interval(
    a,
    b,
    method: str = DEFAULT_INTERVAL,
    confidence: float = 0.95,
    rng: RngLike = None,
    n_resamples: int = 9999,
) -> Interval:
    """Confidence interval for ``mean(a) - mean(b)`` of two viewpoints' run scores.

    ``method`` is ``"bootstrap-t"`` (default: the hull interval, ``"welch"`` below 4 runs
    per viewpoint), ``"welch"``, ``"bca"``, ``"percentile"`` (two-sample bootstrap: each
    viewpoint resampled on its own), or, when ``a[i]`` and ``b[i]`` share a seed (equal
    lengths required), ``"paired"`` (bootstrap-t of the differences) or ``"paired-t"``.
    ``n`` of the result is the smaller sample size.
    """
    method = check_choice(method, DIFFERENCE_METHODS, "method")
    confidence = check_probability(confidence, "confidence")
    x, y = as_scores(a, "a"), as_scores(b, "b")
    n_resamples = check_positive_int(n_resamples, "n_resamples")
    if method in ("paired", "paired-t"):
        return _paired_interval(x, y, method, confidence, rng, n_resamples)
    n = min(x.size, y.size)
    notes: list[str | None] = []
    if method == "bootstrap-t" and n < BOOTSTRAP_T_MIN_N:
        method = "welch"
        notes.append(_small_n_fallback(n, "welch"))
    if method == "welch":
        est, low, high = welch_bounds(x, y, confidence)
        used = "welch"
    elif method == "bootstrap-t":
        r = bootstrap_t(x, y, confidence, as_generator(rng), n_resamples, rule="hull")
        est, low, high, used = r.estimate, r.low, r.high, "bootstrap-t"
        notes.append(skew_warning({"a": x, "b": y}, _DIFF_SKEW))
    else:
        low, high, fell = bootstrap_bounds([x, y], method, confidence, as_generator(rng),
                                           n_resamples)
        est = x.mean() - y.mean()
        used = "percentile" if fell else method
        notes.append(BCA_FALLBACK_WARNING if fell else None)
    zero = "both samples have zero spread" if np.ptp(x) == 0 and np.ptp(y) == 0 else None
    return Interval(
        estimate=float(est), low=float(low), high=float(high), confidence=confidence,
        method=used, n=n,
        warning=join_warnings(coverage_warning(used, n, "difference"), *notes, zero),
    )


def _zero_spread(d: np.ndarray) -> str | None:
    return "all differences are equal: zero-width interval" if np.ptp(d) == 0 else None
