"""Paired scores whose per-seed differences are all equal: the seeds' noise cancels."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as sps

from vpopt.stats import hypothesis as h


@pytest.mark.parametrize("test", ["paired", "paired-t"])
def test_a_seed_only_noise_difference_is_exact_and_consistent(test):
    seeds_noise = np.random.default_rng(3).normal(0, 2, 8)  # each seed's luck, shared
    a, b = -7.0 + seeds_noise, -8.5 + seeds_noise
    r = h.compare(a, b, test=test, rng=0)
    assert r.difference.low == pytest.approx(1.5) and r.difference.high == pytest.approx(1.5)
    assert r.p_value == 0.0 and r.p_value < r.alpha  # the zero-width interval excludes 0
    assert r.statistic == 8.0 and r.power == 1.0 and r.min_detectable_difference == 0.0
    sign_p = sps.binomtest(8, 8, 0.5).pvalue
    assert f"p = {sign_p:.3g}" in r.note and "exactly +1.5" in r.note


def test_no_difference_at_all_is_not_significant():
    a = np.array([-7.0, -6.0, -9.0, -8.0])
    r = h.compare(a, a.copy(), test="paired", rng=0)
    assert r.p_value == 1.0 and r.power == 0.0 and r.difference.estimate == 0.0


def test_unequal_differences_take_the_usual_test():
    a, b = np.array([-7.0, -6.0, -9.0, -8.0, -5.0]), np.array([-8.0, -6.5, -9.2, -9.0, -6.1])
    assert h.exact_pairs(a, b) is None
    r = h.compare(a, b, test="paired-t", rng=0)
    assert r.p_value == pytest.approx(sps.ttest_rel(a, b).pvalue)
