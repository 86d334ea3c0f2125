"""Two-sample tests between viewpoints and ``compare``, which bundles test, effects and power.

Layout: ``a`` and ``b`` are 1-D samples of run scores (one per seed). Tests, all
two-sided:

- ``"bootstrap-t"`` (default): the studentized bootstrap of Welch's statistic, each
  viewpoint resampled on its own, rejecting only when both the equal-tailed and the
  symmetric bootstrap-t test reject (``vpopt.stats.bootstrap_t``). On skewed scores
  with unequal spread it keeps its type-I error nearest alpha of the methods measured
  (docs/statistics.md); below 4 runs per viewpoint it falls back to Welch.
- ``"welch"``: Welch's unequal-variance t, ``scipy.stats.ttest_ind(equal_var=False)``;
  at alpha on Gaussian data, but up to 10% at 5% on skewed scores of unequal spread.
- ``"mannwhitney"``: Mann-Whitney U, ``scipy.stats.mannwhitneyu`` (exact for small samples
  without ties). Conservative at tiny n: at 4 vs 4 the smallest attainable p is 2/70.
- ``"permutation"``: permutation test of the difference of means,
  ``scipy.stats.permutation_test`` (exact when all splits fit in ``n_resamples``).
- ``"paired"``: the same bootstrap-t rule on the per-seed differences (runs matched by
  seed); ``"paired-t"``: paired t, ``scipy.stats.ttest_rel``.

The ``*_test`` functions are the vectorised cores (last axis = runs) shared with
``vpopt.stats.calibration``; ``compare`` validates its input before calling them.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy import stats

from vpopt.stats import effects, power, simpower
from vpopt.stats._checks import (
    RngLike,
    as_generator,
    as_scores,
    check_choice,
    check_positive_int,
    check_probability,
    check_sizes,
)
from vpopt.stats.bootstrap_t import bootstrap_t
from vpopt.stats.choices import DEFAULT_TEST, PAIRED_TESTS, TESTS
from vpopt.stats.intervals import BOOTSTRAP_T_MIN_N, difference_interval
from vpopt.stats.results import Comparison

#: The difference interval each test reports by default (p < alpha iff it excludes 0).
INTERVAL_OF = {"bootstrap-t": "bootstrap-t", "welch": "welch", "mannwhitney": "welch",
               "permutation": "welch", "paired": "paired", "paired-t": "paired-t"}


class TestResult(NamedTuple):
    statistic: float | np.ndarray
    p_value: float | np.ndarray

    __test__ = False  # not a pytest test class, whatever its name says


def welch_test(a, b) -> TestResult:
    r = stats.ttest_ind(a, b, equal_var=False, axis=-1)
    return TestResult(r.statistic, r.pvalue)


def mannwhitney_test(a, b) -> TestResult:
    r = stats.mannwhitneyu(a, b, alternative="two-sided", axis=-1)
    return TestResult(r.statistic, r.pvalue)


def _mean_difference(x, y, axis=-1):
    return np.mean(x, axis=axis) - np.mean(y, axis=axis)


def permutation_test(a, b, rng: RngLike = None, n_resamples: int = 9999) -> TestResult:
    r = stats.permutation_test((a, b), _mean_difference, permutation_type="independent",
                               vectorized=True, n_resamples=n_resamples, axis=-1,
                               rng=as_generator(rng))
    return TestResult(r.statistic, r.pvalue)


def paired_t_test(a, b) -> TestResult:
    r = stats.ttest_rel(a, b, axis=-1)
    return TestResult(r.statistic, r.pvalue)


def bootstrap_t_test(a, b, rng: RngLike = None, n_resamples: int = 9999,
                     alpha: float = 0.05) -> TestResult:
    """Bootstrap-t (hull rule) test of equal means; ``alpha`` only checks ``n_resamples``."""
    r = bootstrap_t(a, b, 1 - alpha, as_generator(rng), n_resamples, rule="hull")
    return TestResult(r.t, r.p_value)


def paired_bootstrap_t_test(a, b, rng: RngLike = None, n_resamples: int = 9999,
                            alpha: float = 0.05) -> TestResult:
    """The bootstrap-t (hull rule) test of mean zero on the differences ``a - b``."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    r = bootstrap_t(d, None, 1 - alpha, as_generator(rng), n_resamples, rule="hull")
    return TestResult(r.t, r.p_value)


def min_attainable_p(n_a: int, n_b: int) -> float:
    """Smallest two-sided p a rank or permutation test can return: 2 / C(n_a + n_b, n_a)."""
    n_a = int(check_sizes(n_a, "n_a", minimum=1))
    n_b = int(check_sizes(n_b, "n_b", minimum=1))
    return min(1.0, 2.0 / math.comb(n_a + n_b, n_a))


def align_by_seed(a, b, seeds_a, seeds_b) -> tuple[np.ndarray, np.ndarray, list]:
    """``a`` and ``b`` reordered so that position i holds the same seed in both.

    Raises ``ValueError`` when the seed sets differ or a seed repeats within a viewpoint.
    """
    sa, sb = list(seeds_a), list(seeds_b)
    if len(sa) != len(a) or len(sb) != len(b):
        raise ValueError("seeds_a/seeds_b must have one seed per score")
    for name, s in (("a", sa), ("b", sb)):
        if len(set(s)) != len(s):
            raise ValueError(f"paired test: seeds of {name} repeat: {sorted(s)}")
    if set(sa) != set(sb):
        raise ValueError(
            "paired test needs the same seeds in both viewpoints; only in a: "
            f"{sorted(set(sa) - set(sb))}, only in b: {sorted(set(sb) - set(sa))}"
        )
    order = sorted(sa)
    ia, ib = {s: i for i, s in enumerate(sa)}, {s: i for i, s in enumerate(sb)}
    return (np.array([a[ia[s]] for s in order]), np.array([b[ib[s]] for s in order]), order)


def _paired_inputs(x, y, seeds_a, seeds_b):
    if (seeds_a is None) != (seeds_b is None):
        raise ValueError("a paired test needs seeds for both viewpoints or for neither")
    if seeds_a is None:
        if x.size != y.size:
            raise ValueError(
                f"paired test: mismatched seeds, {x.size} runs in a and {y.size} in b "
                "(pass seeds_a/seeds_b to match runs by seed)"
            )
        return x, y
    x, y, _ = align_by_seed(x, y, seeds_a, seeds_b)
    return x, y


def _clone(gen: np.random.Generator) -> np.random.Generator:
    """A Generator in the same state: the test and its interval share their resamples."""
    twin = np.random.Generator(type(gen.bit_generator)())
    twin.bit_generator.state = gen.bit_generator.state
    return twin


def _run_test(test, x, y, rng, n_resamples, alpha) -> TestResult:
    if test == "welch":
        r = welch_test(x, y)
    elif test == "mannwhitney":
        r = mannwhitney_test(x, y)
    elif test == "permutation":
        r = permutation_test(x, y, rng=rng, n_resamples=n_resamples)
    elif test == "bootstrap-t":
        r = bootstrap_t_test(x, y, rng, n_resamples, alpha)
    elif test == "paired":
        r = paired_bootstrap_t_test(x, y, rng, n_resamples, alpha)
    else:
        r = paired_t_test(x, y)
    stat, p = float(r.statistic), float(r.p_value)
    if not (math.isfinite(stat) and math.isfinite(p)):
        raise ValueError(f"{test} test is undefined for these scores (zero spread?)")
    return TestResult(stat, p)


def exact_pairs(x, y) -> TestResult | None:
    """The test of paired scores whose per-seed differences are all equal, else ``None``.

    Then the seeds' noise cancels in the pairs (an objective whose noise is the seed's
    alone does this) and the difference is exact: the statistic is the sign count
    (seeds where ``x`` beat ``y`` less those where it lost) and the p-value the limit of
    the paired t test as the spread goes to 0: 0 for a nonzero difference, 1 for none.
    So ``p < alpha`` exactly when the zero-width interval excludes 0, as for every test.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    d = x - y
    # equal up to the rounding of the subtraction: a few ulps of the scores' scale
    ulps = 64 * np.finfo(float).eps * max(1.0, float(np.abs(x).max()), float(np.abs(y).max()))
    if d.size < 2 or np.ptp(d) > ulps:
        return None
    mean = float(d.mean())
    return TestResult(float(np.sign(mean) * d.size) if abs(mean) > ulps else 0.0,
                      0.0 if abs(mean) > ulps else 1.0)


def _exact_note(x, y, exact: TestResult) -> str:
    d, n = float(np.mean(x - y)), int(x.size)
    return (f"every seed's difference is exactly {d:+.4g}: the seeds' noise cancels in the "
            f"pairs, so the difference is exact (p is the paired test's limit at zero "
            f"spread; an exact sign test on these {n} seeds would give "
            f"p = {min(1.0, 2.0 * 0.5 ** n) if exact.statistic else 1.0:.3g})")


def _power_fields(test, x, y, diff, alpha, power_target):
    """``(power, min_detectable_difference, note)`` for the comparison's design."""
    exact = exact_pairs(x, y) if test in PAIRED_TESTS else None
    if exact is not None:
        return (1.0 if exact.statistic else 0.0), 0.0, _exact_note(x, y, exact)
    if test in PAIRED_TESTS:
        d = x - y
        sd = float(d.std(ddof=1))  # > 0: exact_pairs took constant differences
        n_a = n_b = d.size
    else:
        sd = effects.pooled_sd(x, y)
        n_a, n_b = x.size, y.size
    if test in simpower.SIMULATED_TESTS:
        pw = simpower.simulated_power(test, diff / sd, n_a, n_b, alpha)
        mdd = simpower.simulated_mdd(test, n_a, n_b, sd, alpha, power_target)
        return pw, mdd, simpower.note_for(test)
    if min_attainable_p(x.size, y.size) > alpha:
        p_min = min_attainable_p(x.size, y.size)
        return 0.0, math.inf, (f"{test} cannot reach p<{alpha:g} with {x.size} vs {y.size} "
                               f"runs (smallest attainable p = {p_min:.3g})")
    pw = power.power_two_sample(diff / sd, x.size, y.size, alpha)
    mdd = power.min_detectable_difference(x.size, sd, alpha, power_target, n_b=y.size)
    return pw, mdd, "power from the two-sample t approximation"


def _small_n_test(test: str, x, y) -> str:
    """The test actually run: bootstrap-t needs 4 runs per viewpoint (or pairs)."""
    if test in ("bootstrap-t", "paired") and min(x.size, y.size) < BOOTSTRAP_T_MIN_N:
        return "welch" if test == "bootstrap-t" else "paired-t"
    return test


def compare(
    a,
    b,
    test: str = DEFAULT_TEST,
    alpha: float = 0.05,
    power_target: float = 0.8,
    rng: RngLike = None,
    names: tuple[str, str] = ("A", "B"),
    *,
    seeds_a=None,
    seeds_b=None,
    interval: str | None = None,
    n_resamples: int = 9999,
) -> Comparison:
    """Compare viewpoint ``a`` with ``b``: test, difference interval, effect sizes, power.

    ``test`` is ``"bootstrap-t"`` (default), ``"welch"``, ``"mannwhitney"``,
    ``"permutation"``, ``"paired"`` (bootstrap-t of the per-seed differences) or
    ``"paired-t"``. Bootstrap-t tests need 4 runs per viewpoint; with fewer, Welch (or
    the paired t) is run and ``test`` and ``note`` say so. The difference interval has
    confidence ``1 - alpha`` and by default the test's own method (``INTERVAL_OF``), from
    the same resamples, so ``p_value < alpha`` exactly when it excludes 0; ``interval``
    picks another. Paired tests match runs by ``seeds_a``/``seeds_b`` when given, else by
    position; mismatched seeds raise ``ValueError``. ``power`` is the power of the test
    run at the observed difference (simulated, see ``vpopt.stats.simpower``).
    """
    test = check_choice(test, TESTS, "test")
    alpha = check_probability(alpha, "alpha")
    power_target = check_probability(power_target, "power_target")
    n_resamples = check_positive_int(n_resamples, "n_resamples")
    x, y = as_scores(a, str(names[0])), as_scores(b, str(names[1]))
    if np.ptp(x) == 0 and np.ptp(y) == 0:
        raise ValueError(f"{names[0]} and {names[1]} both have zero spread: nothing to test")
    gen = as_generator(rng)
    if test in PAIRED_TESTS:
        x, y = _paired_inputs(x, y, seeds_a, seeds_b)
    asked, test = test, _small_n_test(test, x, y)
    method = interval or INTERVAL_OF[test]
    diff = difference_interval(x, y, method, 1 - alpha, rng=_clone(gen),
                               n_resamples=n_resamples)
    exact = exact_pairs(x, y) if test in PAIRED_TESTS else None
    result = exact or _run_test(test, x, y, gen, n_resamples, alpha)
    g, g_low, g_high = effects.hedges_g_interval(x, y, 1 - alpha)
    pw, mdd, note = _power_fields(test, x, y, diff.estimate, alpha, power_target)
    if test in ("bootstrap-t", "paired") and diff.warning and "skewed" in diff.warning:
        note = f"p-value may be too small: {diff.warning}; {note}"
    if asked != test:
        note = (f"{asked} needs {BOOTSTRAP_T_MIN_N} runs per viewpoint: {test} was run, "
                f"which does not hold up under skewed scores; {note}")
    return Comparison(
        a=str(names[0]), b=str(names[1]), test=test, statistic=result.statistic,
        p_value=result.p_value, p_adjusted=None, difference=diff, hedges_g=g,
        hedges_g_low=g_low, hedges_g_high=g_high,
        prob_improvement=effects.prob_improvement(x, y),
        cliffs_delta=effects.cliffs_delta(x, y), n_a=int(x.size), n_b=int(y.size),
        power=float(pw), min_detectable_difference=float(mdd),
        underpowered=bool(pw < power_target), alpha=alpha, power_target=power_target,
        note=note,
    )
