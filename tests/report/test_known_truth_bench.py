"""The known-truth benchmarks read the committed studies as their READMEs report them
(``benchmarks/bench_known_truth.py``, ``benchmarks/bench_study_price.py``): the decision
study at ``decision`` decided outside the hidden region, its map meets both targets, its
CPU seconds are ``runs.csv``'s, and a study's price at one CPU's seconds is its runs
counted by kind times those seconds."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def truth(benchmark_module):
    return benchmark_module("bench_known_truth")


@pytest.fixture(scope="module")
def price(benchmark_module):
    return benchmark_module("bench_study_price")


def test_the_decision_study_decided_outside_the_hidden_region_and_maps_it(truth):
    study = truth.read_study(REPO / "reports" / "occluded-decision-mf")
    assert study["decision"]["verdict"] == "selected"
    assert study["truth"]["chosen_hides"] == []  # the wall hides no target from it
    assert study["truth"]["coverage_all_hidden"] >= 0.8  # the core
    assert study["truth"]["false_flags"] <= 0.05
    runs = pd.read_csv(REPO / "reports" / "occluded-decision-mf" / "runs.csv")
    assert study["total_cpu_s"] == pytest.approx(runs["compute_s"].sum())
    assert {k: v["runs"] for k, v in study["stages"].items()} == \
        {"screen": 256, "search": 8, "confirm": 8, "check": 2}


def test_the_ratio_states_runs_and_the_count_across_cpus(truth):
    results = {name: truth.read_study(folder) for name, folder in truth.STUDIES.items()}
    line = truth.decision_ratio(results)
    assert "0.56" in line and "not met, as counted" in line
    assert "world-model runs 18 against 72 (0.25)" in line


def test_a_study_is_priced_by_its_runs_at_one_cpus_seconds(price):
    assert price.study_runs("occluded-decision-mf") == {"screen": 256, "full": 18}
    assert price.study_runs("occluded-mf") == {"screen": 512, "full": 72}
    views = price.priced_views(3)
    assert views[0] == (330.2, 10.0) and views[1] == (90.0, 30.0)  # candidate, baseline
    measured = {"standard": [300.0, 310.0, 320.0], "decision": [400.0, 420.0, 410.0],
                "screen": [1.0, 2.0, 3.0]}
    text = price.table(measured, views, 1.0)
    # medians 310, 410, 2.0: 512 * 2 + 72 * 310 = 23,344; 256 * 2 + 18 * 410 = 7,892
    assert "| 23,344 |" in text and "| 7,892 |" in text
    assert "0.34 (target <= 0.33: not met)" in text
