"""Known answers for the estimators, computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from vpopt.stats import cliffs_delta, hedges_g, hedges_g_interval, iqm, prob_improvement
from vpopt.stats.effects import hedges_correction


def test_iqm_hand_examples():
    # n = 8: drop the two smallest and two largest, mean of [3, 4, 5, 6]
    assert iqm([7, 1, 100, 3, 2, 6, 5, 4]) == 4.5
    # n = 4 (Table III): the mean of the middle two, i.e. the median
    assert iqm([-3.9, -3.5, -3.6, -3.1]) == pytest.approx(-3.55)
    x = np.random.default_rng(0).normal(size=13)
    assert iqm(x) == stats.trim_mean(x, 0.25)


def test_prob_improvement_and_cliffs_delta_hand_example():
    a, b = [1, 2, 3], [2, 2, 0]
    # pairs won by a: (1,0) (2,0) (3,*)x3 = 5; tied: (2,2)x2 = 2 -> (5 + 0.5 * 2) / 9
    assert prob_improvement(a, b) == pytest.approx(6 / 9)
    # wins 5 - losses 2 (1<2 twice), over 9 pairs
    assert cliffs_delta(a, b) == pytest.approx(3 / 9)
    assert cliffs_delta(a, b) == pytest.approx(2 * prob_improvement(a, b) - 1)
    assert prob_improvement(b, a) == pytest.approx(1 - prob_improvement(a, b))


def test_hedges_g_hand_example():
    a, b = [1, 2, 3, 4], [2, 3, 4, 5]
    # both variances 5/3, so s_pooled = sqrt(5/3); d = -1 / sqrt(5/3) = -0.7745967
    # J(6) = Gamma(3) / (sqrt(3) Gamma(2.5)) = 2 / (sqrt(3) * 0.75 * sqrt(pi))
    j = 2 / (math.sqrt(3) * 0.75 * math.sqrt(math.pi))
    assert hedges_correction(6) == pytest.approx(j, rel=1e-12)
    assert hedges_correction(6) == pytest.approx(1 - 3 / (4 * 6 - 1), abs=1e-3)  # Hedges' approx
    assert hedges_g(a, b) == pytest.approx(-0.7745967 * j, rel=1e-6)
    assert hedges_g(a, b) == pytest.approx(-0.672835, abs=1e-6)


def test_hedges_g_interval_inverts_noncentral_t():
    a, b = [1.0, 2.5, 3.0, 4.2], [0.1, 1.0, 1.2, 2.0]
    g, low, high = hedges_g_interval(a, b, confidence=0.9)
    j = hedges_correction(6)
    scale = math.sqrt(4 * 4 / 8)
    t_obs = g / j * scale
    # at the bounds the observed t sits at the 95th / 5th percentile of nct(df, delta*scale)
    assert stats.nct.cdf(t_obs, 6, low * scale) == pytest.approx(0.95, abs=1e-8)
    assert stats.nct.cdf(t_obs, 6, high * scale) == pytest.approx(0.05, abs=1e-8)
    assert low < g < high


def test_hedges_g_interval_covers_delta():
    # 400 Gaussian data sets at n = 4 vs 4 with delta = 1: exact interval, ~95% coverage
    rng = np.random.default_rng(5)
    hits = sum(lo <= 1.0 <= hi for _, lo, hi in (
        hedges_g_interval(rng.normal(1, 1, 4), rng.normal(0, 1, 4)) for _ in range(400)))
    assert abs(hits / 400 - 0.95) < 0.035


def test_hedges_g_interval_large_effect_stays_finite():
    # scipy's nct.cdf is NaN in this tail; vpopt falls back to quadrature
    g, low, high = hedges_g_interval([10.0, 10.1, 10.2, 10.05], [0.0, 0.1, 0.2, 0.05])
    assert all(math.isfinite(v) for v in (g, low, high)) and low < g < high
