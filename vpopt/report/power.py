"""The power note of a comparison: how many seeds would detect the observed difference.

Each comparison row (from :func:`vpopt.stats.pairwise`) already carries the test's power
at the observed effect and the smallest difference detectable at its sample sizes. This
module adds the planning number a reader asks next: ``seeds_needed``, the seeds per
viewpoint a two-sided two-sample t test needs to detect the *observed* difference with
the observed pooled spread at power ``StatsSpec.power``, at ``planning_alpha`` = alpha / m
(Bonferroni over the m tests of the family: the strictest level Holm may apply, so the
number is enough whatever the other tests show). Observed effects from 2 to 4 seeds are
noisy, so the number is a rough guide, which the ``power_note`` text says.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from vpopt import stats
from vpopt.report.grid_config import StatsSpec


def _seeds(difference: float, sd: float, alpha: float, power: float) -> int | None:
    if not (math.isfinite(difference) and math.isfinite(sd)) or sd <= 0 or difference == 0:
        return None
    try:
        return stats.seeds_needed(difference, sd, alpha=alpha, power=power)
    except ValueError:  # more than MAX_SEEDS: the difference is negligible
        return None


def power_note(row: dict[str, Any], needed: int | None, spec: StatsSpec) -> str:
    """One sentence on the row's power and the seeds its observed difference needs."""
    n = min(int(row["n_a"]), int(row["n_b"]))
    head = (f"power {float(row['power']):.2f} at the observed difference "
            f"{float(row['difference_estimate']):+.3g} with {n} seeds; ")
    if needed is None:
        return head + "no finite number of seeds detects a zero difference"
    more = "enough already" if needed <= n else f"{needed} seeds per viewpoint"
    return head + (f"{more} for {spec.power:.0%} power at alpha/m = {row['planning_alpha']:.3g}"
                   " (rough: the observed effect is itself noisy)")


def add_power_notes(comparisons: pd.DataFrame, runs: pd.DataFrame, spec: StatsSpec
                    ) -> pd.DataFrame:
    """``comparisons`` with ``pooled_sd``, ``planning_alpha``, ``seeds_needed``, ``power_note``.

    ``runs`` must have ``key`` and ``score`` columns (the analysed runs).
    """
    out = comparisons.copy()
    scores = {k: g["score"].to_numpy(dtype=float) for k, g in runs.groupby("key")}
    m = max(1, len(out))
    planning = spec.alpha / m
    sds, needed, notes = [], [], []
    for row in out.to_dict(orient="records"):
        a, b = scores[row["a"]], scores[row["b"]]
        sd = stats.pooled_sd(a, b)
        k = _seeds(float(row["difference_estimate"]), sd, planning, spec.power)
        row["planning_alpha"] = planning
        sds.append(sd)
        needed.append(k)
        notes.append(power_note(row, k, spec))
    out["pooled_sd"] = sds
    out["planning_alpha"] = planning
    out["seeds_needed"] = pd.array([np.nan if k is None else k for k in needed],
                                   dtype="Int64")
    out["power_note"] = notes
    return out
