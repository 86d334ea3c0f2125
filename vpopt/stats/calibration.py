"""Monte Carlo calibration: measured coverage of the intervals and type-I error of the tests.

These functions simulate many small data sets at once (batched along leading axes) and
run them through the same vectorised cores as the public API (``intervals.*_bounds``,
``hypothesis.*_test``), so what they measure is what ``mean_interval``, ``compare`` and
``pairwise`` do. ``tests/stats`` asserts on them with ~1,000 simulations;
``benchmarks/stats_calibration.py`` prints the tables in ``docs/statistics.md``.

Scenarios (``distribution``):

- ``"gaussian"``: N(0, 1) scores.
- ``"lognormal"``: exp(N(0, 1)), strongly right-skewed (skewness about 6), true mean e^0.5.
- ``"gaussian-unequal-sd"`` (tests only): viewpoint b has twice a's spread, equal means.

For difference intervals, b is drawn with twice a's scale (unequal spreads, so Welch is
exercised); for tests under the null, a and b share one distribution (or differ only in
spread). Paired data add a per-seed effect shared by both viewpoints.
"""

from __future__ import annotations

import math

import numpy as np

from vpopt.stats import hypothesis
from vpopt.stats._checks import RngLike, as_generator, check_choice
from vpopt.stats.intervals import bootstrap_bounds, t_bounds, welch_bounds

DISTRIBUTIONS = ("gaussian", "lognormal")
NULL_SCENARIOS = ("gaussian", "lognormal", "gaussian-unequal-sd")
MEAN_INTERVALS = ("t", "bca", "percentile")
DIFFERENCE_INTERVALS = ("welch", "bca", "percentile")
#: Tests under the null; the two bootstrap rows reject when the difference interval
#: excludes 0 (an interval-as-test), to show what the bootstrap's under-coverage costs.
NULL_TESTS = ("welch", "mannwhitney", "permutation", "paired", "bootstrap-percentile",
              "bootstrap-bca")

# Floats per bootstrap call (sims x resamples x n): keeps a batch near 64 MB.
_BATCH_FLOATS = 8_000_000


def draw(distribution: str, shape: tuple[int, ...], rng: np.random.Generator):
    """``(data, true_mean)`` for a Gaussian or lognormal scenario."""
    distribution = check_choice(distribution, DISTRIBUTIONS, "distribution")
    if distribution == "gaussian":
        return rng.standard_normal(shape), 0.0
    return np.exp(rng.standard_normal(shape)), math.exp(0.5)


def _chunks(n_sims: int, per_sim: int):
    size = max(1, _BATCH_FLOATS // max(per_sim, 1))
    for start in range(0, n_sims, size):
        yield min(size, n_sims - start)


def mean_coverage(method: str, distribution: str, n: int, n_sims: int = 1000,
                  confidence: float = 0.95, n_resamples: int = 999,
                  rng: RngLike = None) -> float:
    """Fraction of ``n_sims`` data sets of size ``n`` whose mean interval covers the truth."""
    method = check_choice(method, MEAN_INTERVALS, "method")
    gen = as_generator(rng)
    hits = 0
    for m in _chunks(n_sims, n * n_resamples):
        x, truth = draw(distribution, (m, n), gen)
        if method == "t":
            _, low, high = t_bounds(x, confidence)
        else:
            low, high, _ = bootstrap_bounds([x], method, confidence, gen, n_resamples)
        hits += int(np.sum((low <= truth) & (truth <= high)))
    return hits / n_sims


def difference_coverage(method: str, distribution: str, n: int, n_sims: int = 1000,
                        confidence: float = 0.95, n_resamples: int = 999,
                        rng: RngLike = None) -> float:
    """Coverage of the interval for mean(a) - mean(b), n runs each, b at twice a's scale."""
    method = check_choice(method, DIFFERENCE_INTERVALS, "method")
    gen = as_generator(rng)
    hits = 0
    for m in _chunks(n_sims, 2 * n * n_resamples):
        a, mu = draw(distribution, (m, n), gen)
        b, _ = draw(distribution, (m, n), gen)
        b, truth = 2.0 * b, mu - 2.0 * mu
        if method == "welch":
            _, low, high = welch_bounds(a, b, confidence)
        else:
            low, high, _ = bootstrap_bounds([a, b], method, confidence, gen, n_resamples)
        hits += int(np.sum((low <= truth) & (truth <= high)))
    return hits / n_sims


def _null_samples(scenario: str, m: int, n: int, gen: np.random.Generator, paired: bool):
    base = "gaussian" if scenario == "gaussian-unequal-sd" else scenario
    a, _ = draw(base, (m, n), gen)
    b, _ = draw(base, (m, n), gen)
    if scenario == "gaussian-unequal-sd":
        b = 2.0 * b
    if paired:  # a seed effect shared by both viewpoints (e.g. an easy initialisation)
        seed_effect = gen.standard_normal((m, n))
        a, b = a + seed_effect, b + seed_effect
    return a, b


def _reject(test: str, a, b, alpha: float, gen, n_resamples: int) -> np.ndarray:
    if test == "welch":
        return hypothesis.welch_test(a, b).p_value < alpha
    if test == "mannwhitney":
        return hypothesis.mannwhitney_test(a, b).p_value < alpha
    if test == "permutation":
        return hypothesis.permutation_test(a, b, gen, n_resamples).p_value < alpha
    if test == "paired":
        return hypothesis.paired_test(a, b).p_value < alpha
    method = test.removeprefix("bootstrap-")
    low, high, _ = bootstrap_bounds([a, b], method, 1 - alpha, gen, n_resamples)
    return (low > 0) | (high < 0)


def type_one_error(test: str, n: int, scenario: str = "gaussian", n_sims: int = 1000,
                   alpha: float = 0.05, n_resamples: int = 999, rng: RngLike = None) -> float:
    """Rejection rate of ``test`` at level ``alpha`` when both viewpoints have equal means."""
    test = check_choice(test, NULL_TESTS, "test")
    scenario = check_choice(scenario, NULL_SCENARIOS, "scenario")
    gen = as_generator(rng)
    rejected = 0
    for m in _chunks(n_sims, 2 * n * n_resamples):
        a, b = _null_samples(scenario, m, n, gen, paired=test == "paired")
        rejected += int(np.sum(_reject(test, a, b, alpha, gen, n_resamples)))
    return rejected / n_sims


def familywise_error(procedure: str, n: int, k: int = 6, n_sims: int = 1000,
                     alpha: float = 0.05, rng: RngLike = None) -> float:
    """P(any false rejection) with ``k`` equal Gaussian viewpoints of ``n`` runs each.

    ``procedure`` is ``"holm"`` (all pairs, Welch + Holm as ``pairwise``), ``"none"`` (all
    pairs, unadjusted Welch) or ``"dunnett"`` (``many_to_one`` against the first).
    """
    procedure = check_choice(procedure, ("holm", "none", "dunnett"), "procedure")
    gen = as_generator(rng)
    x = gen.standard_normal((n_sims, k, n))
    if procedure == "dunnett":
        from scipy.stats import dunnett  # per data set: dunnett is not batched

        hits = sum(bool(np.any(dunnett(*s[1:], control=s[0], rng=gen).pvalue < alpha))
                   for s in x)
        return hits / n_sims
    ia, ib = np.triu_indices(k, 1)
    p = hypothesis.welch_test(x[:, ia, :], x[:, ib, :]).p_value  # (n_sims, pairs)
    if procedure == "none":
        return float(np.mean(np.any(p < alpha, axis=1)))
    return float(np.mean(np.any(holm_adjust(p) < alpha, axis=1)))


def holm_adjust(p_values) -> np.ndarray:
    """Holm step-down adjusted p-values along the last axis (batched).

    Equal to ``statsmodels.stats.multitest.multipletests(p, method="holm")[1]`` row by row
    (tested), which ``pairwise`` uses; statsmodels runs ``gc.collect()`` on every call
    (~50 ms), too slow for thousands of simulated families.
    """
    p = np.asarray(p_values, dtype=float)
    m = p.shape[-1]
    order = np.argsort(p, axis=-1)
    ranked = np.take_along_axis(p, order, axis=-1) * np.arange(m, 0, -1)
    ranked = np.minimum(np.maximum.accumulate(ranked, axis=-1), 1.0)
    out = np.empty_like(ranked)
    np.put_along_axis(out, order, ranked, axis=-1)
    return out
