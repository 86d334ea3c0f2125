"""Power, seeds needed and detectable differences against textbook values and statsmodels."""

from __future__ import annotations

import math

import pytest
from statsmodels.stats.power import TTestIndPower, TTestPower

from vpopt.stats import min_detectable_difference, power_paired, power_two_sample, seeds_needed


@pytest.mark.parametrize(("d", "n"), [(0.5, 64), (0.8, 26), (1.0, 17)])
def test_seeds_needed_cohen_table(d, n):
    # Cohen (1988), Table 2.4.1: n per group, two-sided alpha = .05, power = .80
    assert seeds_needed(d, 1.0) == n
    assert seeds_needed(d * 0.3, 0.3) == n  # only difference / sd matters


@pytest.mark.parametrize(("diff", "sd", "alpha", "power"),
                         [(0.37, 0.3, 0.05, 0.8), (0.25, 0.2, 0.01, 0.9), (0.06, 0.1, 0.05, 0.8),
                          (0.59, 0.3, 0.05, 0.8), (2.0, 1.0, 0.05, 0.95)])
def test_seeds_needed_matches_statsmodels(diff, sd, alpha, power):
    n = TTestIndPower().solve_power(effect_size=diff / sd, alpha=alpha, power=power)
    assert seeds_needed(diff, sd, alpha, power) == max(2, math.ceil(n - 1e-9))


def test_seeds_needed_paired_matches_statsmodels():
    n = TTestPower().solve_power(effect_size=0.5, alpha=0.05, power=0.8)
    assert seeds_needed(0.5, 1.0, paired=True) == math.ceil(n)


@pytest.mark.parametrize("n", [3, 4, 8, 16])
def test_power_and_mdd_match_statsmodels(n):
    ref = TTestIndPower().power(effect_size=1.2, nobs1=n, alpha=0.05, ratio=1.0)
    assert power_two_sample(1.2, n) == pytest.approx(ref, rel=1e-9)
    mdd = min_detectable_difference(n, 0.3)
    d = TTestIndPower().solve_power(nobs1=n, alpha=0.05, power=0.8, ratio=1.0)
    assert mdd == pytest.approx(0.3 * d, rel=1e-6)
    assert power_two_sample(mdd / 0.3, n) == pytest.approx(0.8, abs=1e-8)


def test_unequal_groups_and_paired_power():
    ref = TTestIndPower().power(effect_size=1.0, nobs1=4, alpha=0.05, ratio=2.0)
    assert power_two_sample(1.0, 4, 8) == pytest.approx(ref, rel=1e-9)
    ref = TTestPower().power(effect_size=1.0, nobs=6, alpha=0.05)
    assert power_paired(1.0, 6) == pytest.approx(ref, rel=1e-9)


def test_power_is_finite_where_scipy_nct_is_nan():
    # scipy.stats.nct.cdf(-3.18, 3, 8) is NaN; power must still be defined
    assert 0.99 < power_paired(4.0, 4) <= 1.0
    assert min_detectable_difference(4, 1.0, paired=True) > 0


def test_mdd_falls_with_n():
    mdds = [min_detectable_difference(n, 0.2) for n in (2, 4, 8, 16)]
    assert mdds == sorted(mdds, reverse=True)
