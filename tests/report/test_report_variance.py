"""The report's share of variance explained by the viewpoint (vpopt.report.variance)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from vpopt.cli import main
from vpopt.report.variance import share_of, variance_summary, variance_text
from vpopt.stats.power import power_two_sample

TABLE3_QUICK = Path(__file__).resolve().parents[2] / "reports" / "table3-quick"


def _groups(effects, n, seed):
    rng = np.random.default_rng(seed)
    return {f"v{i}": list(e + rng.normal(0, 1, n)) for i, e in enumerate(effects)}


def test_share_matches_scipy_anova_and_its_detectable_difference_has_the_power():
    groups = _groups([0.0, 0.5, 2.0, -1.0], 6, 1)
    got = share_of(groups)
    f, p = sps.f_oneway(*groups.values())
    assert got["f"] == pytest.approx(f) and got["p_value"] == pytest.approx(p)
    assert (got["viewpoints"], got["seeds"], got["left_out"]) == (4, 6, 0)
    # the detectable difference is the one 6 seeds detect with 80% power, in score units
    d = got["mde"] / got["within_sd"]
    assert power_two_sample(d, 6, 6, 0.05) == pytest.approx(0.8, abs=1e-6)


def test_single_run_viewpoints_are_left_out_and_counted():
    groups = _groups([0.0, 0.0, 0.0], 4, 2) | {"lonely": [3.0]}
    got = share_of(groups)
    assert got["viewpoints"] == 3 and got["left_out"] == 1
    assert share_of({"a": [1.0, 2.0], "b": [3.0]}) is None
    assert share_of({"a": [1.0, 1.0], "b": [1.0, 1.0]}) is None  # no seed noise at all


def test_words_say_whether_the_runs_can_tell_the_viewpoints_apart():
    flat = share_of(_groups([0.0] * 6, 4, 3))
    assert flat["p_value"] >= 0.05
    assert "cannot distinguish this from no viewpoint effect" in variance_text(flat)
    assert f"{flat['mde']:.3f} score units" in variance_text(flat)
    clear = share_of(_groups([0.0, 5.0, 10.0], 6, 4))
    assert clear["p_value"] < 0.01 and clear["icc"] > 0.8
    text = variance_text(clear)
    assert "differ by more than seed noise" in text and "cannot" not in text


def test_summary_groups_runs_by_viewpoint_key():
    runs = pd.DataFrame({"key": ["a", "a", "b", "b", "c"], "score": [1, 2, 5, 6, 9.0]})
    got = variance_summary(runs, 0.95, 0.05)
    assert got["viewpoints"] == 2 and got["left_out"] == 1
    assert got["f"] == pytest.approx(sps.f_oneway([1, 2], [5, 6]).statistic)
    assert variance_summary(runs.iloc[:0], 0.95, 0.05) is None


def test_unequal_seed_sets_are_compared_on_the_shared_seeds():
    # no viewpoint effect at all, but seeds differ in difficulty, and three viewpoints
    # (a study's confirmed ones) ran six more, easier seeds than the other ten
    offset = {1: 0.0, 2: -1.0, **{s: 1.5 for s in range(3, 9)}}
    rng = np.random.default_rng(3)
    plan = [(f"v{i}", [1, 2]) for i in range(10)] + [(f"c{i}", range(1, 9)) for i in range(3)]
    runs = pd.DataFrame([(k, s, offset[s] + rng.normal(0, 0.3)) for k, seeds in plan
                         for s in seeds], columns=["key", "seed", "score"])
    got = variance_summary(runs, 0.95, 0.05)
    shared = runs[runs["seed"].isin([1, 2])]
    f = sps.f_oneway(*[g["score"].to_numpy() for _, g in shared.groupby("key")])
    assert got["f"] == pytest.approx(f.statistic) and got["unshared_runs_left_out"] == 18
    assert "18 runs on other seeds are left out" in variance_text(got)
    every = sps.f_oneway(*[g["score"].to_numpy() for _, g in runs.groupby("key")])
    assert every.pvalue < 0.05 <= got["p_value"]  # the seed sets alone looked like an effect
    assert "unshared_runs_left_out" not in variance_summary(shared, 0.95, 0.05)


def test_report_has_the_section_and_exports_it(tmp_path):
    if not (TABLE3_QUICK / "runs.csv").exists():
        pytest.skip("the committed table3-quick reproduction is not there")
    d = tmp_path / "table3-quick"
    shutil.copytree(TABLE3_QUICK, d)
    assert main(["report", str(d), "--no-renders", "--format", "md,json"]) == 0
    md = (d / "summary.md").read_text()
    section = md.split("## Variance explained by the viewpoint", 1)[1].split("\n## ", 1)[0]
    share = json.loads((d / "viewpoints.json").read_text())["variance_share"]
    runs = pd.read_csv(d / "runs.csv")  # one run is missing: on the 3 seeds all six share
    shared = set.intersection(*(set(g["seed"]) for _, g in runs.groupby(["theta", "phi"])))
    runs = runs[runs["seed"].isin(shared)]
    f, p = sps.f_oneway(*[g["score"].to_numpy() for _, g in runs.groupby(["theta", "phi"])])
    assert share["f"] == pytest.approx(f) and share["p_value"] == pytest.approx(p)
    assert f"p = {share['p_value']:.3g}" in section
