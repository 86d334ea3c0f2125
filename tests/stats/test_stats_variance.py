"""ICC(1) and the one-way F test: against scipy, against a known truth, and bad input."""

import numpy as np
import pytest
from scipy import stats

from vpopt.stats.variance import variance_share


def test_f_and_p_equal_scipy_f_oneway_with_unequal_groups():
    rng = np.random.default_rng(1)
    groups = [rng.normal(m, 1.0, n) for m, n in ((0, 4), (1, 6), (0.5, 5))]
    got = variance_share(groups)
    want = stats.f_oneway(*groups)
    assert got.f == pytest.approx(want.statistic, rel=1e-12)
    assert got.p_value == pytest.approx(want.pvalue, rel=1e-10)
    assert (got.df_between, got.df_within) == (2, 12)


def test_icc_interval_covers_the_true_share_at_its_level():
    # y = a_i + e_ij with var(a) = 1, var(e) = 1: the true ICC is 0.5
    rng = np.random.default_rng(7)
    hits, n_sets = 0, 400
    for _ in range(n_sets):
        a = rng.normal(0, 1, 9)
        data = a[:, None] + rng.normal(0, 1, (9, 6))
        share = variance_share(list(data), confidence=0.9)
        hits += share.low <= 0.5 <= share.high
    assert 0.86 <= hits / n_sets <= 0.94  # Monte Carlo se 0.015 around 0.90


def test_no_viewpoint_effect_gives_a_small_share_and_a_large_p():
    rng = np.random.default_rng(3)
    share = variance_share(list(rng.normal(0, 1, (6, 40))))
    assert abs(share.icc) < 0.1 and share.p_value > 0.01
    strong = variance_share([rng.normal(m, 0.1, 6) for m in range(6)])
    assert strong.icc > 0.95 and strong.p_value < 1e-10
    assert strong.within_sd == pytest.approx(0.1, rel=0.3)


@pytest.mark.parametrize("groups, match", [
    ([[1.0, 2.0]], "at least 2 groups"),
    ([[1.0, 2.0], [3.0]], r"groups\[1\] has 1 value"),
    ([[1.0, np.nan], [1.0, 2.0]], r"groups\[0\] holds non-finite"),
    ([[1.0, 1.0], [2.0, 2.0]], "zero spread"),
])
def test_bad_groups_are_refused_with_the_reason(groups, match):
    with pytest.raises(ValueError, match=match):
        variance_share(groups)


def test_bad_confidence_is_refused():
    with pytest.raises(ValueError, match="confidence"):
        variance_share([[1.0, 2.0], [3.0, 5.0]], confidence=1.5)
