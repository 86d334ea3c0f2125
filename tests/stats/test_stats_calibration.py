"""Coverage and type-I error by simulation: the defaults are calibrated, the rest documented.

Default-run cells are small (400 to 600 simulated data sets, 299 to 499 resamples) with
fixed seeds, through the same vectorised code as the public API; their tolerances allow
for that Monte Carlo noise (SE about 1 point). The full grid, with 2,000 data sets per
cell, is ``benchmarks/stats_calibration.py`` (table in docs/statistics.md); the larger
cells here are marked ``slow``.
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from statsmodels.stats.multitest import multipletests

from vpopt.stats import calibration as cal
from vpopt.stats import compare, difference_interval, mean_interval, pairwise, summarize

ALPHA = 0.05


def test_defaults_are_the_calibrated_methods():
    assert inspect.signature(mean_interval).parameters["method"].default == "bootstrap-t"
    assert inspect.signature(difference_interval).parameters["method"].default == "bootstrap-t"
    assert inspect.signature(compare).parameters["test"].default == "bootstrap-t"
    assert inspect.signature(pairwise).parameters["test"].default == "bootstrap-t"
    assert inspect.signature(summarize).parameters["method"].default == "bootstrap-t"


@pytest.mark.parametrize("n", [4, 8])
def test_bootstrap_t_mean_interval_holds_under_skew_where_t_does_not(n):
    boot = cal.mean_coverage("bootstrap-t", "lognormal", n, n_sims=600, n_resamples=499,
                             rng=10 + n)
    t = cal.mean_coverage("t", "lognormal", n, n_sims=600, rng=10 + n)
    assert boot >= 0.90 and boot > t + 0.02
    gauss = cal.mean_coverage("bootstrap-t", "gaussian", n, n_sims=600, n_resamples=499,
                              rng=20 + n)
    assert abs(gauss - 0.95) <= 0.03


@pytest.mark.parametrize("scenario", ["gaussian", "gaussian-3x", "lognormal", "lognormal-3x",
                                      "skewed-3x"])
def test_default_tests_at_n4_keep_type_one_error_below_8_percent(scenario):
    for test in ("bootstrap-t", "paired"):
        rate = cal.type_one_error(test, 4, scenario, n_sims=500, n_resamples=299, rng=30)
        assert rate <= 0.08 + 0.02, (test, scenario, rate)  # 2 SE of slack


def test_bootstrap_t_rejects_less_than_welch_on_skewed_unequal_spread():
    boot = cal.type_one_error("bootstrap-t", 8, "skewed-3x", n_sims=600, n_resamples=299,
                              rng=40)
    welch = cal.type_one_error("welch", 8, "skewed-3x", n_sims=600, rng=40)
    assert boot < welch


@pytest.mark.parametrize(("test", "effect", "n"), [("bootstrap-t", 2.0, 4), ("welch", 1.0, 8),
                                                   ("paired", 2.0, 8)])
def test_reported_power_matches_measured_power(test, effect, n):
    got, said = cal.measured_power(test, n, effect, n_sims=600, n_resamples=299, rng=50)
    assert abs(got - said) <= 0.06  # 600 sims: SE up to 0.02; the benchmark checks 0.02


@pytest.mark.slow  # a calibration simulation (~8 s on 2 cores)
def test_holm_controls_familywise_error_and_matches_statsmodels():
    fwer = cal.familywise_error("holm", 4, k=6, n_sims=600, rng=3)
    raw = cal.familywise_error("none", 4, k=6, n_sims=600, rng=3)
    assert fwer <= ALPHA + 0.02 and raw > 0.2
    p = np.random.default_rng(0).uniform(size=(30, 15)) ** 3
    ref = np.array([multipletests(row, method="holm")[1] for row in p])
    np.testing.assert_allclose(cal.holm_adjust(p), ref, rtol=1e-15, atol=0)


def test_bootstrap_percentile_as_a_test_is_inflated():
    assert cal.type_one_error("bootstrap-percentile", 4, n_sims=400, n_resamples=299,
                              rng=60) > ALPHA + 0.04


@pytest.mark.slow
@pytest.mark.parametrize("n", [8, 16])
def test_mean_interval_targets_slow(n):
    gauss = cal.mean_coverage("bootstrap-t", "gaussian", n, n_sims=2000, n_resamples=999,
                              rng=70 + n)
    logn = cal.mean_coverage("bootstrap-t", "lognormal", n, n_sims=2000, n_resamples=999,
                             rng=80 + n)
    assert abs(gauss - 0.95) <= 0.015 + 0.01 and logn >= 0.92 - 0.01


def test_wider_sample_alone_is_the_floor_the_skewed_two_sample_cell_approaches():
    # The one-sample test of a true mean on the skewed sample: too high at n = 8 (the
    # sample misses the tail), at alpha with many runs.
    small = cal.wider_sample_alone_error(8, n_sims=2000, n_resamples=299, rng=1)
    large = cal.wider_sample_alone_error(32, n_sims=800, n_resamples=299, rng=1)
    assert 0.055 <= small <= 0.10  # measured 0.057-0.070 over seeds 0-2 (SE 0.005)
    assert abs(large - ALPHA) <= 0.02 and large < small
