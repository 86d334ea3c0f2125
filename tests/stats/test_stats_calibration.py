"""Coverage and type-I error by simulation: the defaults are calibrated, the rest documented.

Each cell simulates 1,000 data sets (bootstrap cells: 999 resamples each) with a fixed
seed, through the same vectorised code as the public API. The Monte Carlo standard error
of a coverage near 95% is 0.7 points, so a +-2.5 point tolerance is about 3.6 SE.
``benchmarks/stats_calibration.py`` measures the same cells with 2,000 simulations.
"""

from __future__ import annotations

import inspect
from functools import cache

import numpy as np
import pytest
from statsmodels.stats.multitest import multipletests

from vpopt.stats import COVERAGE_TOLERANCE, VERIFIED_MIN_N, compare, difference_interval
from vpopt.stats import calibration as cal
from vpopt.stats import mean_interval as mean_interval_fn

SIMS = 1000
RESAMPLES = 999
NOMINAL = 0.95
ALPHA = 0.05
#: Extra slack for cells that the benchmark measured near the tolerance edge (2 SE here).
MC_SLACK = 0.014


@cache
def coverage(kind: str, method: str, dist: str, n: int) -> float:
    fn = cal.mean_coverage if kind == "mean" else cal.difference_coverage
    return fn(method, dist, n, n_sims=SIMS, n_resamples=RESAMPLES, rng=1000 + n)


@cache
def type_one(test: str, n: int, scenario: str = "gaussian") -> float:
    return cal.type_one_error(test, n, scenario, n_sims=SIMS, alpha=ALPHA,
                              n_resamples=RESAMPLES, rng=2000 + n)


@pytest.mark.parametrize("n", [4, 8, 16])
def test_default_mean_interval_is_within_tolerance_on_gaussian_data(n):
    assert inspect.signature(mean_interval_fn).parameters["method"].default == "t"
    assert abs(coverage("mean", "t", "gaussian", n) - NOMINAL) <= COVERAGE_TOLERANCE


@pytest.mark.parametrize("n", [4, 8, 16])
def test_default_difference_interval_is_within_tolerance_on_gaussian_data(n):
    assert inspect.signature(difference_interval).parameters["method"].default == "welch"
    assert abs(coverage("difference", "welch", "gaussian", n) - NOMINAL) <= COVERAGE_TOLERANCE


@pytest.mark.parametrize("method", ["bca", "percentile"])
def test_bootstrap_under_covers_at_n4(method):
    # the known truth: about 80% for a nominal 95% at n = 4 on Gaussian data
    assert coverage("mean", method, "gaussian", 4) < 0.85
    assert coverage("mean", method, "gaussian", 8) < NOMINAL - COVERAGE_TOLERANCE
    assert coverage("difference", method, "gaussian", 4) < 0.90


@pytest.mark.parametrize(("kind", "method"), [("mean", "bca"), ("mean", "percentile"),
                                              ("difference", "bca"),
                                              ("difference", "percentile")])
def test_bootstrap_verified_size_is_consistent(kind, method):
    n = VERIFIED_MIN_N[kind][method]
    assert coverage(kind, method, "gaussian", n) >= NOMINAL - COVERAGE_TOLERANCE - MC_SLACK
    # and the sizes below it that the tests measure are not verified
    for smaller in (4, 8):
        assert coverage(kind, method, "gaussian", smaller) < NOMINAL - COVERAGE_TOLERANCE


@pytest.mark.parametrize("kind", ["mean", "difference"])
def test_coverage_grid_every_method_distribution_and_n(kind):
    methods = cal.MEAN_INTERVALS if kind == "mean" else cal.DIFFERENCE_INTERVALS
    for method in methods:
        for dist in cal.DISTRIBUTIONS:
            cells = [coverage(kind, method, dist, n) for n in (4, 8, 16)]
            assert all(0.5 < c <= 1.0 for c in cells), (method, dist, cells)
            if method in ("bca", "percentile"):  # the bootstrap improves with n
                assert cells[0] < cells[2], (method, dist, cells)


@pytest.mark.parametrize("n", [4, 8, 16])
def test_skewed_data_under_covers_for_every_method(n):
    # documented, not fixed: lognormal(0, 1) scores (skewness ~6) defeat all three
    # at these n; the t-interval is still the best of them or close to it
    cells = {m: coverage("mean", m, "lognormal", n) for m in cal.MEAN_INTERVALS}
    assert max(cells.values()) < NOMINAL - COVERAGE_TOLERANCE
    assert cells["t"] >= max(cells.values()) - 0.02


@pytest.mark.parametrize("n", [4, 8])
def test_welch_and_paired_type_one_error_near_alpha(n):
    assert abs(type_one("welch", n) - ALPHA) <= 0.025
    assert abs(type_one("welch", n, "gaussian-unequal-sd") - ALPHA) <= 0.025
    assert abs(type_one("paired", n) - ALPHA) <= 0.025


@pytest.mark.parametrize("n", [4, 8])
def test_rank_and_permutation_tests_hold_alpha(n):
    for test in ("mannwhitney", "permutation"):
        assert type_one(test, n) <= ALPHA + 0.025
    # exact tests at 4 vs 4 are conservative: only 2 of 70 splits give p < 0.05
    if n == 4:
        assert type_one("permutation", 4) <= 2 / 70 + 0.015


@pytest.mark.parametrize("n", [4, 8])
def test_bootstrap_as_a_test_is_inflated(n):
    # documented as inflated, never a default: "interval excludes 0" rejects too often
    assert type_one("bootstrap-percentile", n) > ALPHA + 0.025
    assert inspect.signature(compare).parameters["test"].default == "welch"


def test_holm_controls_familywise_error_and_matches_statsmodels():
    fwer = cal.familywise_error("holm", 4, k=6, n_sims=SIMS, rng=3)
    raw = cal.familywise_error("none", 4, k=6, n_sims=SIMS, rng=3)
    assert fwer <= ALPHA + 0.02 and raw > 0.2
    p = np.random.default_rng(0).uniform(size=(30, 15)) ** 3
    ref = np.array([multipletests(row, method="holm")[1] for row in p])
    np.testing.assert_allclose(cal.holm_adjust(p), ref, rtol=1e-15, atol=0)
