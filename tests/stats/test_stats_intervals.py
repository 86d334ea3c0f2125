"""Intervals against scipy on the same data, BCa fallback, warnings and reproducibility."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from vpopt.stats import VERIFIED_MIN_N, Interval, difference_interval, mean_interval

A = np.array([-3.41, -3.62, -3.55, -3.70])
B = np.array([-3.95, -3.80, -4.02, -3.71, -3.99])


def test_t_interval_matches_scipy():
    ci = mean_interval(A, "t", confidence=0.9)
    low, high = stats.t.interval(0.9, A.size - 1, loc=A.mean(), scale=stats.sem(A))
    assert (ci.low, ci.high) == pytest.approx((low, high), rel=1e-12)
    assert ci.estimate == pytest.approx(A.mean())
    assert (ci.method, ci.n, ci.confidence, ci.warning) == ("t", 4, 0.9, None)


def test_welch_interval_matches_scipy():
    ci = difference_interval(A, B, "welch")
    ref = stats.ttest_ind(A, B, equal_var=False).confidence_interval(0.95)
    assert (ci.low, ci.high) == pytest.approx((ref.low, ref.high), rel=1e-12)
    assert ci.estimate == pytest.approx(A.mean() - B.mean())
    assert ci.method == "welch" and ci.n == 4


@pytest.mark.parametrize("method", ["bca", "percentile"])
def test_bootstrap_interval_matches_scipy(method):
    ci = mean_interval(A, method, rng=3, n_resamples=999)
    ref = stats.bootstrap((A,), np.mean, method=method, n_resamples=999,
                          rng=np.random.default_rng(3)).confidence_interval
    assert (ci.low, ci.high) == pytest.approx((ref.low, ref.high), rel=1e-12)


def test_two_sample_bootstrap_matches_scipy():
    ci = difference_interval(A, B, "bca", rng=4, n_resamples=999)

    def stat(x, y, axis=-1):
        return x.mean(axis=axis) - y.mean(axis=axis)

    ref = stats.bootstrap((A, B), stat, method="bca", n_resamples=999,
                          rng=np.random.default_rng(4)).confidence_interval
    assert (ci.low, ci.high) == pytest.approx((ref.low, ref.high), rel=1e-12)


def test_paired_t_interval_is_t_interval_of_differences():
    b = A - np.array([0.3, 0.1, 0.25, 0.4])
    ci = difference_interval(A, b, "paired-t")
    ref = mean_interval(A - b, "t")
    assert (ci.low, ci.high, ci.method) == (ref.low, ref.high, "paired-t")


def test_bca_degenerate_falls_back_to_percentile_and_says_so():
    ci = mean_interval([2.0, 2.0, 2.0, 2.0], "bca", rng=0, n_resamples=199)
    assert ci.method == "percentile"
    assert "bca degenerate, fell back to percentile" in ci.warning
    assert (ci.low, ci.high) == (2.0, 2.0)


def test_small_n_bootstrap_warns_with_verified_size():
    ci = mean_interval(A, "bca", rng=0, n_resamples=199)
    need = VERIFIED_MIN_N["mean"]["bca"]
    assert ci.warning == f"n=4 below {need}, the smallest n at which 'bca' coverage was verified"
    big = mean_interval(np.random.default_rng(0).normal(size=need), "bca", rng=0,
                        n_resamples=199)
    assert big.warning is None


def test_default_is_bootstrap_t_with_small_n_fallback():
    assert mean_interval(A, rng=0).method == "bootstrap-t"
    assert difference_interval(A, B, rng=0).method == "bootstrap-t"
    small = mean_interval(A[:3], rng=0)
    assert small.method == "t" and "too few runs for bootstrap-t" in small.warning
    assert difference_interval(A[:3], B, rng=0).method == "welch"


def test_same_seed_same_interval_and_generator_accepted():
    one = mean_interval(A, "bca", rng=11, n_resamples=999)
    two = mean_interval(A, "bca", rng=11, n_resamples=999)
    three = mean_interval(A, "bca", rng=np.random.default_rng(11), n_resamples=999)
    assert one == two == three
    assert mean_interval(A, "bca", rng=12, n_resamples=999) != one


def test_interval_dict_round_trip():
    ci = mean_interval(A, "percentile", rng=1, n_resamples=199)
    assert Interval.from_dict(ci.to_dict()) == ci
    assert ci.contains(ci.estimate) and ci.width > 0
