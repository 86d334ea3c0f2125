"""The validity table's verdicts (``benchmarks/bench_validity.py``) on known truths."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats


@pytest.fixture(scope="module")
def bench(benchmark_module):
    return benchmark_module("bench_validity")


def test_a_paired_row_is_scipys_paired_t_interval(bench):
    rng = np.random.default_rng(0)
    bad = rng.normal(-6, 1, 6)
    good = bad + 1.5 + rng.normal(0, 0.3, 6)
    row = bench.paired_row("s", "whole run", list(bad), list(good), 10.0)
    d = good - bad
    low, high = stats.t.interval(0.95, 5, loc=d.mean(), scale=stats.sem(d))
    assert row.n == 6 and np.isclose(row.diff, d.mean())
    assert np.isclose(row.low, low) and np.isclose(row.high, high)
    assert row.verdict() == "orders"
    flipped = bench.paired_row("s", "whole run", list(good), list(bad), None)
    assert flipped.verdict() == "wrong way"


def test_an_unclear_row_says_what_its_seeds_could_detect_and_a_missing_run_is_skipped(bench):
    row = bench.paired_row("s", "r", [-6.0, -5.0, None, -6.5], [-5.5, -5.8, -4.0, -6.0], None)
    assert row.n == 3 and row.verdict() == "cannot tell" and "detects >= " in row.note
    empty = bench.paired_row("s", "r", [None], [None], None)
    assert empty.verdict() == "no data yet" and empty.diff is None


def test_the_ray_cast_sees_both_views_of_every_perception_truth_and_the_geometry_orders(bench):
    from vpopt.scene.files import load_scene

    for name, (bad, good) in bench.SUITE.items():
        scene = load_scene(name)
        ray = bench.ray_cast_row(name, scene, bad, good)
        assert ray.bad == ray.good == 1.0 and ray.verdict() == "cannot tell"
        geometry = bench.geometry_row(name, scene, bad, good)
        assert geometry.verdict() == "orders" and geometry.diff > 0.5


def test_the_occlusion_rows_read_the_committed_decision_records(bench):
    rows = {r.rung: r for r in bench.occlusion_rows()}
    assert rows["ray cast (share seen)"].verdict() == "orders"
    g0 = rows["reward model, G = 0"]
    assert g0.n == 3 and g0.verdict() == "orders"
    assert rows["whole run (decision)"].n == 2
