"""How much of a report's score variance the viewpoint explains, and the words for it.

:func:`variance_summary` is the one-way random-effects ANOVA of
:func:`vpopt.stats.variance.variance_share` over the viewpoints with at least two runs
(ICC(1) with its interval, the F test that every viewpoint has the same mean) on the
seeds they all share, plus the
smallest difference between two viewpoints that a two-sided two-sample t test detects
with 80% power at the smallest seed count of those viewpoints and the within-viewpoint
(seed) sd. The signal benchmark (``benchmarks/bench_signal.py``) and every report use it,
so the two never disagree on what "the viewpoint explains X%" means.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import pandas as pd

from vpopt.stats.power import min_detectable_difference
from vpopt.stats.variance import variance_share

POWER = 0.8


def share_of(groups: Mapping[str, Sequence[float]], confidence: float = 0.95,
             alpha: float = 0.05) -> dict[str, Any] | None:
    """The variance share over ``groups`` (``{viewpoint: [score per run]}``), or None.

    Groups with fewer than two runs are left out (and counted in ``left_out``); fewer than
    two groups left gives None.
    """
    full = {k: list(v) for k, v in groups.items() if len(v) >= 2}
    if len(full) < 2:
        return None
    try:
        share = variance_share(list(full.values()), confidence=confidence)
    except ValueError:  # every viewpoint's runs identical: no seed noise to compare with
        return None
    n = min(len(v) for v in full.values())
    mde = (min_detectable_difference(n, share.within_sd, alpha=alpha, power=POWER)
           if share.within_sd > 0 else 0.0)
    return {**share.to_dict(), "viewpoints": len(full), "seeds": n,
            "left_out": len(groups) - len(full), "mde": mde, "mde_power": POWER,
            "mde_alpha": alpha}


def shared_seed_runs(runs: pd.DataFrame) -> tuple[pd.DataFrame, int]:
    """The runs on the seeds every viewpoint with >= 2 runs shares, and how many were left.

    Seeds differ in difficulty: every viewpoint shares a seed's data and initial
    weights. A study's confirmed viewpoints have 8 seeds where its other trials have 2,
    so over all runs the viewpoints also differ by *which* seeds they ran (measured in
    reports/sphere-standard: its second seed averages -8.33 over 33 viewpoints, the six
    confirm-only seeds -6.8 to -7.7), and the F test would count that as a viewpoint
    effect. Unchanged when every viewpoint has the same seeds, has no ``seed`` column,
    or fewer than two seeds are shared.
    """
    if "seed" not in runs.columns:
        return runs, 0
    sets = [set(g["seed"]) for _, g in runs.groupby("key") if len(g) >= 2]
    common = set.intersection(*sets) if len(sets) >= 2 else set()
    if len(common) < 2 or all(s == common for s in sets):
        return runs, 0
    kept = runs[runs["seed"].isin(common)]
    return kept, len(runs) - len(kept)


def variance_summary(runs: pd.DataFrame, confidence: float, alpha: float
                     ) -> dict[str, Any] | None:
    """:func:`share_of` over a report's runs (columns ``key``, ``score``, ``seed``) on
    the seeds the viewpoints share (:func:`shared_seed_runs`)."""
    if runs.empty:
        return None
    kept, dropped = shared_seed_runs(runs)
    groups = {k: g["score"].to_numpy(float).tolist() for k, g in kept.groupby("key")}
    out = share_of(groups, confidence, alpha)
    if out is not None and dropped:
        out["unshared_runs_left_out"] = dropped
    return out


def variance_text(v: Mapping[str, Any]) -> str:
    """One paragraph a user can read: the share, its interval, the F test, what it means."""
    pct = f"{100 * max(v['icc'], 0.0):.0f}%"
    ci = f"{100 * max(v['low'], 0.0):.0f}% to {100 * max(v['high'], 0.0):.0f}%"
    head = (f"The viewpoint explains about {pct} of the score's variance across runs "
            f"(ICC(1) {v['icc']:.2f}, {100 * v['confidence']:g}% interval "
            f"[{v['low']:.2f}, {v['high']:.2f}], i.e. {ci}; {v['viewpoints']} viewpoints, "
            f"at least {v['seeds']} seeds each). F test that all viewpoints are equal: "
            f"F = {v['f']:.2f} on ({v['df_between']}, {v['df_within']}) df, "
            f"p = {v['p_value']:.3g}.")
    if v["p_value"] >= v["mde_alpha"]:
        tail = (f" The runs cannot distinguish this from no viewpoint effect at all: seed "
                f"noise (sd {v['within_sd']:.3f} within a viewpoint) dominates, and two "
                f"viewpoints would have to differ by about {v['mde']:.3f} score units for "
                f"{v['seeds']} seeds to detect it with {100 * v['mde_power']:.0f}% power.")
    else:
        tail = (f" The viewpoints differ by more than seed noise (sd {v['within_sd']:.3f} "
                f"within a viewpoint; the viewpoint effect's estimated sd is "
                f"{v['between_sd']:.3f}).")
    if v.get("unshared_runs_left_out"):
        tail += (f" Computed on the seeds every viewpoint shares; {v['unshared_runs_left_out']}"
                 " runs on other seeds are left out, because seeds differ in difficulty and "
                 "unequal seed sets would count that as a viewpoint effect.")
    return head + tail
