"""summarize / pairwise / many_to_one on tidy run frames, against numpy, statsmodels, scipy."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats
from statsmodels.stats.multitest import multipletests

from vpopt.stats import (
    Comparison,
    from_frame,
    many_to_one,
    pairwise,
    summarize,
    viewpoint_key,
)


def test_viewpoint_key_is_stable_and_matches_viewpoint_label():
    assert viewpoint_key(45, 30) == "theta=45 phi=30"
    assert viewpoint_key(45.0, 30.0) == viewpoint_key(405, 30) == "theta=45 phi=30"
    assert viewpoint_key(-90, 45) == "theta=270 phi=45"
    assert viewpoint_key(-0.0, 30) == viewpoint_key(360, 30) == "theta=0 phi=30"
    viewpoint = pytest.importorskip("vpopt.scene.viewpoint")
    for t, p in [(0.0, 30.0), (45.0, 45.0), (-90.0, 12.5), (359.9, 90.0)]:
        assert viewpoint_key(t, p) == viewpoint.Viewpoint(t, p).label()


def test_summarize_columns_order_and_values(runs, table_iii):
    s = summarize(runs, method="t")
    for col in ["theta", "phi", "key", "n", "mean", "median", "iqm", "std", "low", "high",
                "method", "warning", "seeds"]:
        assert col in s.columns
    # Table I order: phi first, then theta
    assert list(zip(s["theta"], s["phi"], strict=True)) == list(table_iii)
    g = runs[(runs.theta == 45) & (runs.phi == 30)]["score"].to_numpy()
    row = s.set_index("key").loc["theta=45 phi=30"]
    assert row["n"] == 4 and row["seeds"] == "0,1,2,3"
    assert row["mean"] == pytest.approx(g.mean()) and row["std"] == pytest.approx(g.std(ddof=1))
    assert row["median"] == pytest.approx(np.median(g))
    assert row["iqm"] == pytest.approx(stats.trim_mean(g, 0.25))
    lo, hi = stats.t.interval(0.95, 3, loc=g.mean(), scale=stats.sem(g))
    assert (row["low"], row["high"]) == pytest.approx((lo, hi))
    assert row["method"] == "t" and row["warning"] is None and row["radius"] == 1.6


def test_summarize_bootstrap_reports_method_and_warning(runs):
    s = summarize(runs, method="bca", rng=0)
    assert set(s["method"]) <= {"bca", "percentile"}
    assert s["warning"].str.contains("below").all()
    assert s.equals(summarize(runs, method="bca", rng=0))


def test_pairwise_holm_matches_statsmodels(runs):
    p = pairwise(runs, test="welch")
    assert len(p) == 15
    ref = multipletests(p["p_value"].to_numpy(), method="holm")[1]
    np.testing.assert_allclose(p["p_adjusted"].to_numpy(), ref, rtol=0, atol=0)
    assert (p["significant"] == (p["p_adjusted"] < 0.05)).all()
    first = runs[runs.phi.eq(30) & runs.theta.eq(0)]["score"]
    second = runs[runs.phi.eq(30) & runs.theta.eq(45)]["score"]
    row = p.iloc[0]
    assert (row["a"], row["b"]) == ("theta=0 phi=30", "theta=45 phi=30")
    assert row["p_value"] == stats.ttest_ind(first, second, equal_var=False).pvalue
    comparisons = from_frame(p, Comparison)
    assert comparisons[0].p_adjusted == row["p_adjusted"]


def test_pairwise_given_pairs_and_paired_test(runs):
    pairs = [("theta=90 phi=30", "theta=0 phi=30"), ("theta=90 phi=30", "theta=45 phi=45")]
    p = pairwise(runs, test="paired-t", pairs=pairs)
    assert list(zip(p["a"], p["b"], strict=True)) == pairs
    x = runs[runs.theta.eq(90) & runs.phi.eq(30)].sort_values("seed")["score"]
    y = runs[runs.theta.eq(0) & runs.phi.eq(30)].sort_values("seed")["score"]
    assert p.iloc[0]["p_value"] == stats.ttest_rel(x, y).pvalue
    assert (p["test"] == "paired-t").all()


def test_many_to_one_matches_scipy_dunnett(runs):
    m = many_to_one(runs, baseline=(90, 30), rng=3)
    assert len(m) == 5 and (m["b"] == "theta=90 phi=30").all()
    keys = [k for k in summarize(runs)["key"] if k != "theta=90 phi=30"]
    assert list(m["a"]) == keys
    by_key = {k: g["score"].to_numpy() for k, g in
              runs.assign(key=[viewpoint_key(t, p) for t, p in zip(runs.theta, runs.phi,
                                                                   strict=True)]).groupby("key")}
    ref = stats.dunnett(*[by_key[k] for k in keys], control=by_key["theta=90 phi=30"],
                        rng=np.random.default_rng(3))
    np.testing.assert_array_equal(m["p_value"].to_numpy(), ref.pvalue)
    np.testing.assert_array_equal(m["statistic"].to_numpy(), ref.statistic)
    ci = ref.confidence_interval(0.95)
    np.testing.assert_array_equal(m["difference_low"].to_numpy(), ci.low)
    assert (m["difference_method"] == "dunnett").all()
    assert (m["p_adjusted"] == m["p_value"]).all()


def test_frames_ignore_extra_columns_and_accept_string_seeds(runs_factory):
    runs = runs_factory().assign(budget="smoke", seed=lambda d: "s" + d["seed"].astype(str))
    s = summarize(runs)
    assert s["seeds"].iloc[0] == "s0,s1,s2,s3"
    assert isinstance(pairwise(runs, test="paired"), pd.DataFrame)
