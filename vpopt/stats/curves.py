"""Learning-curve bands: mean and confidence band across seeds at each logged generation.

Input layout (``curves``): a long DataFrame with one row per logged evaluation and columns
``theta``, ``phi``, ``seed``, ``generation``, ``reward`` (extra columns are ignored). A
``RunResult.curve`` of ``[(generation, reward)]`` becomes rows by adding the run's
viewpoint and seed. Output: one row per (viewpoint, generation) with the t-interval of
the mean across seeds, for plots like the paper's Figs. 7 to 9.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from vpopt.stats._checks import check_probability
from vpopt.stats.frames import check_frame
from vpopt.stats.intervals import coverage_warning

CURVE_COLUMNS = ("theta", "phi", "seed", "generation", "reward")


def learning_curve_bands(curves: pd.DataFrame, confidence: float = 0.95) -> pd.DataFrame:
    """Per (theta, phi, generation): ``mean``, ``low``, ``high``, ``n`` (seeds), ``std``.

    Columns: theta, phi, key, generation, n, mean, std, low, high, confidence, method
    (``"t"``), warning. Rows are sorted by phi, theta, generation. Raises ``ValueError``
    for missing columns, NaN values, a (viewpoint, seed, generation) logged twice, or a
    generation logged by fewer than two seeds (no band can be drawn from one curve; drop
    or align those generations first).
    """
    confidence = check_probability(confidence, "confidence")
    df = check_frame(curves, CURVE_COLUMNS, "curves")
    dup = df.duplicated(["key", "seed", "generation"], keep=False)
    if dup.any():
        first = df.loc[dup, ["key", "seed", "generation"]].iloc[0].tolist()
        raise ValueError(f"curves logs a (viewpoint, seed, generation) twice, e.g. {first}")
    cells = df.groupby(["key", "generation"], sort=False)
    out = cells.agg(theta=("theta", "first"), phi=("phi", "first"), n=("reward", "size"),
                    mean=("reward", "mean"), std=("reward", "std")).reset_index()
    thin = out[out["n"] < 2]
    if not thin.empty:
        examples = thin[["key", "generation"]].head(5).values.tolist()
        raise ValueError(f"{len(thin)} (viewpoint, generation) cell(s) have a single seed, "
                         f"e.g. {examples}; a band needs at least two seeds")
    n = out["n"].to_numpy(dtype=float)
    # The same Student t interval as mean_interval(method="t"), one cell per row.
    half = stats.t.ppf(0.5 + confidence / 2, n - 1) * out["std"].to_numpy() / np.sqrt(n)
    out["low"] = out["mean"] - half
    out["high"] = out["mean"] + half
    out["confidence"] = confidence
    out["method"] = "t"
    out["warning"] = [coverage_warning("t", int(k)) for k in out["n"]]
    out["n"] = out["n"].astype(int)
    out = out.sort_values(["phi", "theta", "generation"], kind="stable").reset_index(drop=True)
    cols = ["theta", "phi", "key", "generation", "n", "mean", "std", "low", "high",
            "confidence", "method", "warning"]
    return out[cols]
