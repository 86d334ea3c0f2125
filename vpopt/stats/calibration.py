"""Monte Carlo calibration: measured coverage of the intervals and type-I error of the tests.

These functions simulate many small data sets at once (batched along leading axes) and
run them through the same vectorised cores as the public API (``intervals.*_bounds``,
``hypothesis.*_test``), so what they measure is what ``mean_interval``, ``compare`` and
``pairwise`` do. ``tests/stats`` asserts on them with ~1,000 simulations;
``benchmarks/stats_calibration.py`` prints the tables in ``docs/statistics.md``.

Scenarios (``distribution``):

- ``"gaussian"``: N(0, 1) scores.
- ``"lognormal"``: exp(N(0, 0.75^2)), right-skewed (skewness 3.3), true mean e^0.28125.

For difference intervals, b is drawn with three times a's scale (unequal spreads).
Tests under the null (``NULL_SCENARIOS``) draw a and b with equal means, each scaled to
unit spread before b is stretched: ``gaussian``/``lognormal`` (same distribution),
``*-3x`` (b has three times a's spread) and ``skewed-3x`` (a lognormal with sigma 0.25,
skewness 0.8; b the sigma-0.75 lognormal at three times the spread: the wider sample is
also the more skewed). Paired tests see the same a and b plus a per-seed effect shared by
both, so they test the differences a - b.
"""

from __future__ import annotations

import math

import numpy as np

from vpopt.stats import hypothesis, simpower
from vpopt.stats._checks import RngLike, as_generator, check_choice
from vpopt.stats.bootstrap_t import bootstrap_t
from vpopt.stats.intervals import bootstrap_bounds, t_bounds, welch_bounds

LOGNORMAL_SIGMA = 0.75
DISTRIBUTIONS = ("gaussian", "lognormal")
NULL_SCENARIOS = ("gaussian", "gaussian-3x", "lognormal", "lognormal-3x", "skewed-3x")
MEAN_INTERVALS = ("bootstrap-t", "t", "bca", "percentile")
DIFFERENCE_INTERVALS = ("bootstrap-t", "welch", "bca", "percentile")
#: Tests under the null; the two bootstrap rows reject when the difference interval
#: excludes 0 (an interval-as-test), to show what the bootstrap's under-coverage costs.
NULL_TESTS = ("bootstrap-t", "welch", "mannwhitney", "permutation", "paired", "paired-t",
              "bootstrap-percentile", "bootstrap-bca")

# Floats per bootstrap call (sims x resamples x n): keeps a batch near 64 MB.
_BATCH_FLOATS = 8_000_000


def _lognormal(shape, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Lognormal draws standardised to mean 0 and sd 1 (the shape kept)."""
    mean = math.exp(sigma**2 / 2)
    sd = mean * math.sqrt(math.expm1(sigma**2))
    return (np.exp(sigma * rng.standard_normal(shape)) - mean) / sd


def draw(distribution: str, shape: tuple[int, ...], rng: np.random.Generator):
    """``(data, true_mean)`` for a Gaussian or lognormal scenario."""
    distribution = check_choice(distribution, DISTRIBUTIONS, "distribution")
    if distribution == "gaussian":
        return rng.standard_normal(shape), 0.0
    return (np.exp(LOGNORMAL_SIGMA * rng.standard_normal(shape)),
            math.exp(LOGNORMAL_SIGMA**2 / 2))


def _chunks(n_sims: int, per_sim: int):
    size = max(1, _BATCH_FLOATS // max(per_sim, 1))
    for start in range(0, n_sims, size):
        yield min(size, n_sims - start)


def _mean_bounds(method, x, confidence, gen, n_resamples):
    if method == "t":
        return t_bounds(x, confidence)[1:]
    if method == "bootstrap-t":
        r = bootstrap_t(x, None, confidence, gen, n_resamples, rule="equal")
        return r.low, r.high
    return bootstrap_bounds([x], method, confidence, gen, n_resamples)[:2]


def mean_coverage(method: str, distribution: str, n: int, n_sims: int = 1000,
                  confidence: float = 0.95, n_resamples: int = 999,
                  rng: RngLike = None) -> float:
    """Fraction of ``n_sims`` data sets of size ``n`` whose mean interval covers the truth."""
    method = check_choice(method, MEAN_INTERVALS, "method")
    gen = as_generator(rng)
    hits = 0
    for m in _chunks(n_sims, n * n_resamples):
        x, truth = draw(distribution, (m, n), gen)
        low, high = _mean_bounds(method, x, confidence, gen, n_resamples)
        hits += int(np.sum((low <= truth) & (truth <= high)))
    return hits / n_sims


def difference_coverage(method: str, distribution: str, n: int, n_sims: int = 1000,
                        confidence: float = 0.95, n_resamples: int = 999,
                        rng: RngLike = None) -> float:
    """Coverage of the interval for mean(a) - mean(b), n runs each, b at 3x a's scale."""
    method = check_choice(method, DIFFERENCE_INTERVALS, "method")
    gen = as_generator(rng)
    hits = 0
    for m in _chunks(n_sims, 2 * n * n_resamples):
        a, mu = draw(distribution, (m, n), gen)
        b, _ = draw(distribution, (m, n), gen)
        b, truth = 3.0 * b, mu - 3.0 * mu
        if method == "welch":
            _, low, high = welch_bounds(a, b, confidence)
        elif method == "bootstrap-t":
            r = bootstrap_t(a, b, confidence, gen, n_resamples, rule="hull")
            low, high = r.low, r.high
        else:
            low, high, _ = bootstrap_bounds([a, b], method, confidence, gen, n_resamples)
        hits += int(np.sum((low <= truth) & (truth <= high)))
    return hits / n_sims


def null_samples(scenario: str, m: int, n: int, gen: np.random.Generator,
                 paired: bool = False):
    """``(a, b)``, ``m`` data sets of ``n`` runs each with equal means (module docstring)."""
    scenario = check_choice(scenario, NULL_SCENARIOS, "scenario")
    base = scenario.removesuffix("-3x")
    if base == "gaussian":
        a, b = gen.standard_normal((m, n)), gen.standard_normal((m, n))
    else:
        a = _lognormal((m, n), 0.25 if base == "skewed" else LOGNORMAL_SIGMA, gen)
        b = _lognormal((m, n), LOGNORMAL_SIGMA, gen)
    if scenario.endswith("-3x"):
        b = 3.0 * b
    if paired:  # a seed effect shared by both viewpoints (e.g. an easy initialisation)
        seed_effect = gen.standard_normal((m, n))
        a, b = a + seed_effect, b + seed_effect
    return a, b


def _p_values(test: str, a, b, alpha: float, gen, n_resamples: int) -> np.ndarray:
    if test == "welch":
        return hypothesis.welch_test(a, b).p_value
    if test == "mannwhitney":
        return hypothesis.mannwhitney_test(a, b).p_value
    if test == "permutation":
        return hypothesis.permutation_test(a, b, gen, n_resamples).p_value
    if test == "paired-t":
        return hypothesis.paired_t_test(a, b).p_value
    if test == "paired":
        return hypothesis.paired_bootstrap_t_test(a, b, gen, n_resamples, alpha).p_value
    return hypothesis.bootstrap_t_test(a, b, gen, n_resamples, alpha).p_value


def _reject(test: str, a, b, alpha: float, gen, n_resamples: int) -> np.ndarray:
    if test.startswith("bootstrap-") and test != "bootstrap-t":
        method = test.removeprefix("bootstrap-")
        low, high, _ = bootstrap_bounds([a, b], method, 1 - alpha, gen, n_resamples)
        return (low > 0) | (high < 0)
    return _p_values(test, a, b, alpha, gen, n_resamples) < alpha


def type_one_error(test: str, n: int, scenario: str = "gaussian", n_sims: int = 1000,
                   alpha: float = 0.05, n_resamples: int = 999, rng: RngLike = None) -> float:
    """Rejection rate of ``test`` at level ``alpha`` when both viewpoints have equal means."""
    test = check_choice(test, NULL_TESTS, "test")
    gen = as_generator(rng)
    rejected = 0
    for m in _chunks(n_sims, 2 * n * n_resamples):
        a, b = null_samples(scenario, m, n, gen, paired=test in ("paired", "paired-t"))
        rejected += int(np.sum(_reject(test, a, b, alpha, gen, n_resamples)))
    return rejected / n_sims


def wider_sample_alone_error(n: int, n_sims: int = 1000, alpha: float = 0.05,
                             n_resamples: int = 999, rng: RngLike = None) -> float:
    """Rejection rate of the hull bootstrap-t test of a true mean on one sample alone.

    The sample is ``lognormal-3x``'s wider one (sigma 0.75) without its narrow partner:
    as the spread ratio grows, the two-sample test of equal means becomes this test, so
    its rate is the floor that ratio-3 cells approach (docs/statistics.md, "Not met").
    """
    gen = as_generator(rng)
    rejected = 0
    for m in _chunks(n_sims, n * n_resamples):
        x = _lognormal((m, n), LOGNORMAL_SIGMA, gen)  # standardised: true mean 0
        r = bootstrap_t(x, None, 1 - alpha, gen, n_resamples, rule="hull")
        rejected += int(np.sum((r.low > 0) | (r.high < 0)))
    return rejected / n_sims


def measured_power(test: str, n: int, effect: float, n_sims: int = 1000,
                   alpha: float = 0.05, n_resamples: int = 999,
                   rng: RngLike = None) -> tuple[float, float]:
    """``(measured, reported)`` power of ``test`` at ``effect`` sd on Gaussian scores.

    Measured: the rejection rate over ``n_sims`` fresh data sets (paired tests: Gaussian
    differences with sd 1); reported: ``simpower.simulated_power``, what ``compare`` says.
    """
    test = check_choice(test, simpower.SIMULATED_TESTS, "test")
    gen = as_generator(rng)
    paired = test in ("paired", "paired-t")
    rejected = 0
    for m in _chunks(n_sims, 2 * n * n_resamples):
        a = gen.standard_normal((m, n)) + effect
        b = np.zeros((m, n)) if paired else gen.standard_normal((m, n))
        rejected += int(np.sum(_p_values(test, a, b, alpha, gen, n_resamples) < alpha))
    return rejected / n_sims, simpower.simulated_power(test, effect, n, n, alpha)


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
