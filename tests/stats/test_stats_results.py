"""JSON/CSV round trips without loss, and reproducible resampling that leaves np.random alone."""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pandas as pd

from vpopt.stats import (
    Comparison,
    Interval,
    compare,
    difference_interval,
    from_frame,
    many_to_one,
    mean_interval,
    pairwise,
    summarize,
    to_frame,
)


def _csv_round_trip(frame: pd.DataFrame) -> pd.DataFrame:
    buf = io.StringIO()
    frame.to_csv(buf, index=False)
    buf.seek(0)
    # pandas 3 parses floats round-trip exactly by default (and deprecates float_precision)
    if int(pd.__version__.split(".")[0]) < 3:
        return pd.read_csv(buf, float_precision="round_trip")
    return pd.read_csv(buf)


def _examples() -> list[Comparison]:
    a, b = [0.31, 0.52, 0.47, 0.40], [0.12, 0.33, 0.05, 0.29]
    adjusted = compare(a, b, names=("theta=0 phi=30", "theta=90 phi=30"))
    adjusted.p_adjusted = 0.5
    return [adjusted, compare(a, b, "permutation", rng=1),
            compare(a[:3], b[:3], "mannwhitney"),  # note set, infinite detectable difference
            compare(a, b, "paired", seeds_a=[0, 1, 2, 3], seeds_b=[3, 2, 1, 0])]


def test_comparison_json_round_trip():
    for c in _examples():
        back = Comparison.from_dict(json.loads(json.dumps(c.to_dict())))
        assert back == c
    assert math.isinf(_examples()[2].min_detectable_difference)


def test_comparison_csv_round_trip():
    originals = _examples()
    frame = to_frame(originals)
    assert "difference_low" in frame.columns and "difference" not in frame.columns
    assert from_frame(_csv_round_trip(frame), Comparison) == originals


def test_interval_csv_and_json_round_trip():
    intervals = [mean_interval([1.0, 2.5, 2.0]), mean_interval([1.0, 2.5, 2.0], "bca", rng=2,
                                                               n_resamples=199),
                 difference_interval([1.0, 2.0, 3.0], [0.5, 0.7, 0.2])]
    assert from_frame(_csv_round_trip(to_frame(intervals)), Interval) == intervals
    for ci in intervals:
        assert Interval.from_dict(json.loads(json.dumps(ci.to_dict()))) == ci


def test_pairwise_frame_round_trip(runs):
    p = pairwise(runs, test="permutation", rng=0)
    back = _csv_round_trip(p)
    assert from_frame(back, Comparison) == from_frame(p, Comparison)


def test_same_seed_same_results(runs):
    assert pairwise(runs, test="permutation", rng=3).equals(pairwise(runs, test="permutation",
                                                                     rng=3))
    assert many_to_one(runs, (90, 30), rng=3).equals(many_to_one(runs, (90, 30), rng=3))
    assert summarize(runs, "percentile", rng=3).equals(summarize(runs, "percentile", rng=3))


def test_global_numpy_rng_untouched(runs):
    np.random.seed(1234)
    before = np.random.get_state()
    x = [0.3, 0.5, 0.1, 0.45]
    for rng in (None, 7, np.random.default_rng(7)):
        mean_interval(x, "bca", rng=rng, n_resamples=199)
        difference_interval(x, [0.1, 0.2, 0.0, 0.3], "percentile", rng=rng, n_resamples=199)
        compare(x, [0.1, 0.2, 0.0, 0.3], "permutation", rng=rng, n_resamples=199)
        many_to_one(runs, (90, 30), rng=rng)
        summarize(runs, "bca", rng=rng)
    after = np.random.get_state()
    assert before[0] == after[0] and np.array_equal(before[1], after[1])
    assert before[2:] == after[2:]
