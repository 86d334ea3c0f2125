"""The select rule on the paper's claims: a race among each claim's viewpoints on a grid.

A grid runs every viewpoint on the same seeds, so each claim of the paper that names a
best viewpoint is a ranking-and-selection question, the one a study's race answers
(:func:`vpopt.stats.selection.select`: Kim & Nelson's fully sequential procedure, paired
on the seeds). Each race here replays that rule on the claim's viewpoints, seed by seed
in the grid's seed order, with the report's δ, ``alpha`` and ``first_stage`` and the
seeds every contestant shares as its cap. It ends as a study's race ends:

- ``selected``: one viewpoint is within δ of the best of the race with probability
  ``>= 1 - alpha`` (the others were eliminated);
- ``equivalent``: the survivors are within δ of each other (no order worth δ);
- ``max_seeds``: undecided at the grid's seeds; ``seeds_needed`` is the most seeds a
  viewpoint the race could take with the variances it saw (``Selection.max_stage``
  without the grid's cap).

The races, in order: tilt 30° against 45° at each pan (the paper: 30° wins at every
pan), the three pans at tilt 30° (the paper: pan 90° is best), the three pans at tilt 45°
(the paper: small differences) and the whole grid (which viewpoint a study would pick).
Layout in: the report's runs (``key``, ``theta``, ``phi``, ``seed``, ``score``; optional
``seed_index``); out: one row per race (``RACE_COLUMNS``). Pure: no resampling.
"""

from __future__ import annotations

from typing import Any

import pandas as pd

from vpopt.report.data import shared_seeds
from vpopt.report.equivalence_claim import margin
from vpopt.scene.viewpoint import PAPER_GRID
from vpopt.stats import selection

RACE_COLUMNS = ["race", "paper", "contestants", "seeds", "first_stage", "delta", "ending",
                "chosen", "survivors", "eliminated", "seeds_needed", "verdict"]

#: the paper's pans and tilts (Table I), from ``PAPER_GRID``
PAPER_GRID_AXES = (tuple(sorted({float(t) for _, t, _ in PAPER_GRID})),
                   tuple(sorted({float(p) for _, _, p in PAPER_GRID})))


def _races() -> list[tuple[str, str, list[tuple[float, float]]]]:
    thetas, phis = PAPER_GRID_AXES
    out = [(f"tilt 30° vs 45° at pan {t:g}°", "tilt 30° best", [(t, 30.0), (t, 45.0)])
           for t in thetas]
    out.append(("pans at tilt 30°", "pan 90° best", [(t, 30.0) for t in thetas]))
    out.append(("pans at tilt 45°", "differences small", [(t, 45.0) for t in thetas]))
    out.append(("all six viewpoints", "pan 90°, tilt 30° best",
                [(t, p) for p in phis for t in thetas]))
    return out


def _label(theta: float, phi: float) -> str:
    return f"θ={theta:g} φ={phi:g}"


def _paired_table(runs: pd.DataFrame, keys: list[str]) -> list[list[float]]:
    """Each key's scores on the seeds every key ran, in the grid's seed order."""
    order = "seed_index" if "seed_index" in runs else "seed"
    shared = shared_seeds(runs, keys)
    by_key = {k: runs[runs["key"] == k].drop_duplicates("seed").set_index("seed")["score"]
              for k in keys}
    first = runs[runs["key"] == keys[0]].sort_values(order)["seed"]
    seeds = [s for s in dict.fromkeys(first) if s in shared]
    return [[float(by_key[k][s]) for s in seeds] for k in keys]


def seeds_needed(sel: selection.Selection) -> int | None:
    """An undecided race's seeds a viewpoint to close, at the variances it saw (not capped
    by the grid's seeds, as ``Selection.max_stage`` is); ``None`` once decided."""
    if sel.reason != "max_seeds" or sel.variances is None:
        return None
    s2 = max(sel.variances[i][j] for i in sel.survivors for j in sel.survivors if i != j)
    return selection.seeds_to_decide(sel.h2, s2, sel.delta, sel.n0)


def _verdict(sel: selection.Selection, labels: list[str], alpha: float) -> str:
    conf = f"{100 * (1 - alpha):g}%"
    if sel.reason == "selected":
        return f"decided: {labels[sel.chosen]} is within δ of the best ({conf})"
    if sel.reason == "equivalent":
        names = ", ".join(labels[i] for i in sel.survivors)
        return f"decided: {names} are within δ of each other ({conf})"
    left = ", ".join(labels[i] for i in sel.survivors)
    need = seeds_needed(sel)
    need = (f"; at the variances seen it could need up to {need} seeds a viewpoint"
            if need else "")
    return f"undecided after {sel.stage} seeds: {left} remain{need}"


def _race_row(runs, name, paper, points, delta, spec) -> dict[str, Any]:
    cells = [runs[(runs["theta"] == t) & (runs["phi"] == p)] for t, p in points]
    row = {"race": name, "paper": paper, "contestants": len(points), "first_stage":
           spec.first_stage, "delta": delta}
    if any(c.empty for c in cells) or delta is None:
        why = "no δ" if delta is None else "a viewpoint has no runs"
        return {**row, "seeds": 0, "verdict": f"not raced: {why}"}
    keys = [str(c["key"].iloc[0]) for c in cells]
    labels = [_label(t, p) for t, p in points]
    table = _paired_table(runs, keys)
    n = len(table[0])
    if n < spec.first_stage:
        return {**row, "seeds": n, "verdict": f"not raced: {n} shared seeds, fewer than "
                                              f"the first stage's {spec.first_stage}"}
    sel = selection.select(table, delta, spec.alpha, n0=spec.first_stage, max_seeds=n)
    out = {"seeds": n, "ending": sel.reason,
           "chosen": labels[sel.chosen] if sel.chosen is not None else None,
           "survivors": ", ".join(labels[i] for i in sel.survivors),
           "eliminated": ", ".join(f"{labels[i]} after {r}" for i, r in
                                   sorted(sel.eliminated.items())),
           "seeds_needed": seeds_needed(sel), "verdict": _verdict(sel, labels, spec.alpha)}
    return {**row, **out}


def claim_races(runs: pd.DataFrame, spec: Any) -> pd.DataFrame:
    """One row per race (module doc) on ``runs``; ``spec`` is the report's ``StatsSpec``.

    Races need δ (``margin``: ``spec.delta`` or ``delta_normalised`` of the runs'
    blind-to-oracle range); a race whose viewpoint is missing, or with fewer shared seeds
    than ``spec.first_stage``, is listed as not raced, with why; runs at none of the
    paper's six viewpoints give no rows.
    """
    on_grid = [(t, p) for t in PAPER_GRID_AXES[0] for p in PAPER_GRID_AXES[1]
               if ((runs["theta"] == t) & (runs["phi"] == p)).any()]
    if not on_grid:  # a grid of other viewpoints: the paper's claims are not about it
        return pd.DataFrame(columns=RACE_COLUMNS)
    delta, _ = margin(runs, spec)
    rows = [_race_row(runs, name, paper, points, delta, spec)
            for name, paper, points in _races()]
    out = pd.DataFrame(rows, columns=RACE_COLUMNS)
    out["seeds_needed"] = out["seeds_needed"].astype("Int64")  # a count, blank if decided
    return out
