"""The select rule on the paper's claims: each race is stats.selection.select on the
claim's viewpoints, paired on the grid's seeds in seed order."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from vpopt.report.claim_races import RACE_COLUMNS, claim_races
from vpopt.stats import StatsSpec
from vpopt.stats.selection import select

BLIND, ORACLE = -17.5, -2.0  # δ = 0.1 of the range: 1.55
POINTS = [(t, p) for p in (30.0, 45.0) for t in (0.0, 45.0, 90.0)]


def _grid(means: dict, n: int = 6, sd: float = 0.3, seed: int = 0) -> pd.DataFrame:
    """A paper grid's runs: ``means[(theta, phi)]`` plus a per-seed effect they share."""
    rng = np.random.default_rng(seed)
    shared = rng.normal(0, 1.0, n)
    seeds = rng.permutation(10_000)[:n]  # seed values out of order: seed_index orders
    rows = []
    for (theta, phi) in POINTS:
        x = means.get((theta, phi), -8.0) + shared + rng.normal(0, sd, n)
        rows += [{"key": f"theta={theta:g} phi={phi:g}", "theta": theta, "phi": phi,
                  "seed": int(s), "seed_index": i, "score": v,
                  "normalised_score": (v - BLIND) / (ORACLE - BLIND)}
                 for i, (s, v) in enumerate(zip(seeds, x, strict=True))]
    return pd.DataFrame(rows)


def _race(table: pd.DataFrame, name: str) -> dict:
    return table.set_index("race").loc[name].to_dict()


def test_a_clear_best_is_selected_and_each_race_is_the_study_rule():
    runs = _grid({(90.0, 30.0): -3.0}, sd=0.2)
    out = claim_races(runs, StatsSpec())
    assert list(out.columns) == RACE_COLUMNS and len(out) == 6
    pan = _race(out, "pans at tilt 30°")
    assert pan["ending"] == "selected" and pan["chosen"] == "θ=90 φ=30"
    assert "decided: θ=90 φ=30 is within δ of the best" in pan["verdict"]
    assert _race(out, "all six viewpoints")["chosen"] == "θ=90 φ=30"
    # the same table, by hand, in seed_index order
    at30 = runs[runs["phi"] == 30.0].sort_values("seed_index")
    table = [at30[at30["theta"] == t]["score"].tolist() for t in (0.0, 45.0, 90.0)]
    sel = select(table, 0.1 * (ORACLE - BLIND), 0.05, n0=5, max_seeds=6)
    assert sel.chosen == 2 and pan["eliminated"].count("after") == 2


def test_equal_views_end_equivalent():
    out = claim_races(_grid({}, sd=0.05), StatsSpec())
    assert (out["ending"] == "equivalent").all()
    assert "within δ of each other" in _race(out, "pans at tilt 45°")["verdict"]


def test_too_few_seeds_for_the_noise_is_undecided_with_the_seeds_it_needs():
    runs = _grid({(0.0, 30.0): -7.0}, sd=3.0, seed=3)
    row = _race(claim_races(runs, StatsSpec()), "tilt 30° vs 45° at pan 0°")
    assert row["ending"] == "max_seeds" and pd.isna(row["chosen"])
    assert row["seeds_needed"] > 6
    assert f"up to {row['seeds_needed']} seeds" in row["verdict"]


def test_a_race_short_of_its_first_stage_or_of_a_view_says_why():
    runs = _grid({}, n=4)
    out = claim_races(runs, StatsSpec())
    assert out["verdict"].str.contains("4 shared seeds, fewer than the first stage's 5").all()
    gone = claim_races(runs[runs["theta"] != 90.0], StatsSpec(first_stage=3))
    assert "a viewpoint has no runs" in _race(gone, "pans at tilt 30°")["verdict"]
    assert _race(gone, "tilt 30° vs 45° at pan 0°")["ending"] in ("selected", "equivalent",
                                                                   "max_seeds")


@pytest.mark.parametrize("bad", [1, 0, 2.5, True])
def test_a_bad_first_stage_is_refused(bad):
    with pytest.raises(ValueError, match="stats.first_stage"):
        StatsSpec(first_stage=bad)


def test_a_grid_of_other_viewpoints_has_no_races():
    runs = _grid({}).assign(theta=lambda d: d["theta"] + 10.0)
    assert claim_races(runs, StatsSpec()).empty
