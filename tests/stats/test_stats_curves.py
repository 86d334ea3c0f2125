"""learning_curve_bands: per (viewpoint, generation) mean and t band across seeds."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from vpopt.stats import learning_curve_bands, mean_interval


def test_bands_match_mean_interval_per_cell(curves):
    bands = learning_curve_bands(curves)
    assert len(bands) == 2 * 5
    assert list(bands.columns[:9]) == ["theta", "phi", "key", "generation", "n", "mean", "std",
                                       "low", "high"]
    assert (bands["n"] == 3).all()
    assert list(bands["generation"][:5]) == [0, 10, 20, 30, 40]
    for _, row in bands.iterrows():
        cell = curves[(curves.theta == row.theta) & (curves.generation == row.generation)]
        ci = mean_interval(cell["reward"].to_numpy())
        assert (row["mean"], row["low"], row["high"]) == pytest.approx(
            (ci.estimate, ci.low, ci.high), rel=1e-12)


def test_band_confidence_level(curves):
    narrow = learning_curve_bands(curves, confidence=0.5)
    wide = learning_curve_bands(curves, confidence=0.99)
    assert np.all(wide["high"] - wide["low"] > narrow["high"] - narrow["low"])


def test_single_seed_generation_is_an_error(curves):
    extra = curves.iloc[[0]].assign(generation=999)
    with pytest.raises(ValueError, match="single seed"):
        learning_curve_bands(pd.concat([curves, extra]))


def test_duplicate_logged_evaluation_is_an_error(curves):
    with pytest.raises(ValueError, match="twice"):
        learning_curve_bands(pd.concat([curves, curves.iloc[[3]]]))
