"""From a report directory's runs to its numbers: viewpoints, tests, Table III, claims.

:func:`analyse` is the single place where a report computes statistics; every exporter
(markdown, HTML, CSV, JSON, LaTeX, plots, the notebook) formats its :class:`Analysis`.
All estimates come from :mod:`vpopt.stats`:

- ``viewpoints``: :func:`vpopt.stats.summarize` (the stats default: bootstrap-t interval
  of the mean score, t below 4 runs) for every viewpoint with at least two runs, plus
  single-run viewpoints with no interval; the normalised score's mean and interval
  likewise; ``collapsed`` / ``collapse_rate``: the runs whose VAE collapsed (scored as
  image-blind, kept in every statistic: runs are never dropped).
- ``comparisons``: :func:`vpopt.stats.pairwise`, one multiple-comparison family at a time
  (``family``), with a ``question`` per row and a seeds-needed power note; the test is
  ``StatsSpec.test`` (the stats default, bootstrap-t, unless the grid file names another).
  Grid family (a grid, or the paper's six points inside a study): tilt pairs at each pan
  and pan pairs at each tilt, the tests the paper's discussion rests on. A study with a
  confirm stage: the confirm family, each confirmed candidate against the baseline on
  the confirm seeds with the paired default test (the comparisons its decision rests
  on). A study without one: the study family, the top viewpoints against the best of
  the paper's viewpoints.
- ``cells``: the grid laid out as Table III (tilt down, pan across), the better tilt of
  each pan column marked, the paper's value beside each cell.
- ``claims``: :func:`vpopt.report.paper.agreement`.
- ``races``: a grid's select rule on each claim, :func:`vpopt.report.claim_races.claim_races`
  (empty for a study, whose own race is in its ``best.json``).
- ``bands``: :func:`vpopt.stats.learning_curve_bands` over viewpoints with >= 2 seeds.
- ``variance``: :func:`vpopt.report.variance.variance_summary`, the share of the score's
  variance the viewpoint explains (ICC(1), its interval, the F test, the detectable
  difference), over every viewpoint with >= 2 runs.

Power note: each comparison row already carries the test's power at the observed effect
and the smallest difference detectable at its sample sizes; :func:`add_power_notes` adds
``seeds_needed``, the seeds per viewpoint a two-sided two-sample t test needs to detect
the *observed* difference with the observed pooled spread at power ``StatsSpec.power``,
at ``planning_alpha`` = alpha / m (Bonferroni over the m tests of the family: the
strictest level Holm may apply, so the number suffices whatever the other tests show).
Effects observed from 2 to 4 seeds are noisy, so the number is a rough guide, which the
``power_note`` text says.

Resampling: every :mod:`vpopt.stats` call gets its own Generator seeded with
``StatsSpec.seed`` (:meth:`StatsSpec.rng`), so rebuilding a report gives the same numbers
and a fresh ``vpopt.stats`` call with ``rng=spec.rng()`` reproduces any of them.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from vpopt import stats
from vpopt.report.data import ReportData, analysis_curves, analysis_runs, shared_seeds
from vpopt.report.paper import agreement, paper_value
from vpopt.report.variance import variance_summary
from vpopt.stats import StatsSpec

TOP_K = 5
#: seeds per viewpoint beyond which a power note just says "more than this".
MAX_SEEDS = 100_000


@dataclass
class Analysis:
    """A report's statistics (see the module docstring); frames may be empty, not None."""

    runs: pd.DataFrame
    viewpoints: pd.DataFrame
    comparisons: pd.DataFrame
    cells: pd.DataFrame
    claims: pd.DataFrame
    bands: pd.DataFrame
    spec: StatsSpec
    thetas: list[float] = field(default_factory=list)
    phis: list[float] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    best_set: dict[str, Any] | None = None
    variance: dict[str, Any] | None = None
    races: pd.DataFrame = field(default_factory=pd.DataFrame)

    @property
    def best(self) -> dict[str, Any] | None:
        """The viewpoint with the highest mean score among those with >= 2 runs."""
        rated = self.viewpoints[self.viewpoints["n"] >= 2]
        if rated.empty:
            rated = self.viewpoints
        return None if rated.empty else rated.sort_values("estimate").iloc[-1].to_dict()


def _normalised(group: pd.DataFrame, spec: StatsSpec) -> tuple[float, float, float]:
    values = pd.to_numeric(group.get("normalised_score"), errors="coerce").to_numpy(float)
    if values.size == 0 or not np.all(np.isfinite(values)):
        return np.nan, np.nan, np.nan
    if values.size < 2:
        return float(values[0]), np.nan, np.nan
    ci = stats.mean_interval(values, confidence=spec.confidence, rng=spec.rng())
    return ci.estimate, ci.low, ci.high


def _collapses(runs: pd.DataFrame, table: pd.DataFrame) -> None:
    """``table``'s ``collapsed`` (runs with status "collapsed") and ``collapse_rate``."""
    status = runs["status"] if "status" in runs else pd.Series("ok", index=runs.index)
    counts = (status.fillna("ok").astype(str) == "collapsed").groupby(runs["key"]).sum()
    table["collapsed"] = [int(counts.get(k, 0)) for k in table["key"]]
    table["collapse_rate"] = table["collapsed"] / table["n"]


def viewpoint_table(runs: pd.DataFrame, spec: StatsSpec) -> pd.DataFrame:
    """One row per viewpoint, best first: estimate, low, high, method, n, seeds, ... ."""
    confidence = spec.confidence
    counts = runs.groupby("key")["seed"].size()
    rated = runs[runs["key"].isin(counts[counts >= 2].index)]
    parts = []
    if not rated.empty:
        summary = stats.summarize(rated, confidence=confidence, rng=spec.rng())
        parts.append(summary.rename(columns={"mean": "estimate"}))
    single = runs[runs["key"].isin(counts[counts < 2].index)]
    if not single.empty:
        parts.append(pd.DataFrame({
            "theta": single["theta"], "phi": single["phi"], "radius": single["radius"],
            "key": single["key"], "n": 1, "estimate": single["score"],
            "median": single["score"], "iqm": single["score"], "std": np.nan,
            "low": np.nan, "high": np.nan, "confidence": confidence, "method": "single run",
            "warning": "one run: no interval", "seeds": single["seed"].astype(str)}))
    table = pd.concat(parts, ignore_index=True)
    groups = dict(tuple(runs.groupby("key")))
    norm = [_normalised(groups[k], spec) for k in table["key"]]
    table["normalised_estimate"] = [v[0] for v in norm]
    table["normalised_low"] = [v[1] for v in norm]
    table["normalised_high"] = [v[2] for v in norm]
    from vpopt.experiment.records import paper_label

    table["label"] = [paper_label(t, p) for t, p in zip(table["theta"], table["phi"],
                                                          strict=True)]
    table["paper"] = [paper_value(t, p) for t, p in zip(table["theta"], table["phi"],
                                                        strict=True)]
    _collapses(runs, table)
    table = table.sort_values("estimate", ascending=False, kind="stable").reset_index(drop=True)
    table.insert(0, "rank", np.arange(1, len(table) + 1))
    return table


def grid_axes(data: ReportData, viewpoints: pd.DataFrame) -> tuple[list[float], list[float]]:
    """The pans and tilts of the Table III layout (``[], []`` if there is none)."""
    if data.kind == "grid":
        grid = data.config().get("grid") or {}
        thetas = sorted({float(t) % 360.0 for t in grid.get("thetas", [])}
                        or set(viewpoints["theta"]))
        phis = sorted({float(p) for p in grid.get("phis", [])} or set(viewpoints["phi"]))
        return thetas, phis
    paper = viewpoints[viewpoints["label"] != ""]
    if (paper["n"] >= 2).sum() < 2:  # a study without two rated paper points: no table
        return [], []
    return [0.0, 45.0, 90.0], [30.0, 45.0]


def grid_cells(viewpoints: pd.DataFrame, thetas: list[float], phis: list[float]
               ) -> pd.DataFrame:
    """Table III cells: one row per (phi, theta) with the estimate, interval, n, paper."""
    rows = []
    for phi in phis:
        for theta in thetas:
            hit = viewpoints[(viewpoints["theta"] == theta) & (viewpoints["phi"] == phi)]
            row = {"phi": phi, "theta": theta, "paper": paper_value(theta, phi)}
            if hit.empty:
                row.update(key=stats.viewpoint_key(theta, phi), n=0, estimate=np.nan)
            else:
                row.update({k: hit.iloc[0][k] for k in (
                    "key", "label", "n", "estimate", "low", "high", "method", "seeds",
                    "normalised_estimate", "normalised_low", "normalised_high")})
            rows.append(row)
    cells = pd.DataFrame(rows)
    cells["n"] = cells["n"].astype(int)
    rated = cells["n"] >= 2
    cells["best_tilt"] = False  # the paper's bold: the better tilt in each pan column
    cells["paper_best_tilt"] = False
    for _, col in cells.groupby("theta"):
        got = col[rated.loc[col.index]]
        if len(got) >= 2:
            cells.loc[got["estimate"].idxmax(), "best_tilt"] = True
        paper = col.dropna(subset=["paper"])
        if len(paper) >= 2:
            cells.loc[paper["paper"].idxmax(), "paper_best_tilt"] = True
    return cells


def grid_pairs(cells: pd.DataFrame) -> list[tuple[str, str, str]]:
    """``(key_a, key_b, question)``: tilts at each pan, then pans at each tilt."""
    rated = cells[cells["n"] >= 2]
    out = []
    for theta, col in rated.groupby("theta", sort=True):
        for a, b in itertools.combinations(col.sort_values("phi").itertuples(), 2):
            out.append((a.key, b.key, f"tilt {a.phi:g}° vs {b.phi:g}° at pan {theta:g}°"))
    for phi, row in rated.groupby("phi", sort=True):
        for a, b in itertools.combinations(row.sort_values("theta").itertuples(), 2):
            out.append((a.key, b.key, f"pan {a.theta:g}° vs {b.theta:g}° at tilt {phi:g}°"))
    return out


def study_pairs(viewpoints: pd.DataFrame) -> list[tuple[str, str, str]]:
    """The top viewpoints against the best paper viewpoint (or against the top one)."""
    rated = viewpoints[viewpoints["n"] >= 2]
    paper = rated[rated["label"] != ""]
    if not paper.empty:
        base = paper.iloc[0]
        name = f"paper viewpoint {base['label']}"
    elif len(rated) >= 2:
        base, name = rated.iloc[0], "the best viewpoint"
    else:
        return []
    others = rated[rated["key"] != base["key"]].head(TOP_K)
    return [(r.key, base["key"], f"{r.key} vs {name} ({base['key']})")
            for r in others.itertuples()]


def _key_at(viewpoints: pd.DataFrame, vp: dict[str, Any]) -> str | None:
    key = stats.viewpoint_key(vp["theta"], vp["phi"])
    return key if key in set(viewpoints["key"]) else None


def confirm_pairs(data: ReportData, viewpoints: pd.DataFrame) -> list[tuple[str, str, str]]:
    """Each confirmed candidate of ``best.json`` against its confirmed baseline."""
    best = data.best or {}
    base = best.get("baseline") or {}
    base_key = _key_at(viewpoints, base["viewpoint"]) if base.get("confirm") else None
    if base_key is None:
        return []
    pairs = []
    for c in best.get("candidates") or []:
        key = _key_at(viewpoints, c["viewpoint"]) if c.get("confirm") else None
        if key is not None and key != base_key:
            pairs.append((key, base_key, f"{c['label']} ({key}) vs the baseline, paper "
                                         f"viewpoint {base['paper_point']} ({base_key})"))
    return pairs


def _study_family(data: ReportData, runs: pd.DataFrame, viewpoints: pd.DataFrame,
                  spec: StatsSpec, notes: list[str]) -> pd.DataFrame | None:
    confirmed = confirm_pairs(data, viewpoints)
    if not confirmed:
        return _family(runs, study_pairs(viewpoints), "study", spec, notes)
    # the confirm runs share their seeds: the paired test, as the study's decision used
    paired = dataclasses.replace(spec, test=stats.DEFAULT_PAIRED_TEST)
    seeds = shared_seeds(runs, {k for pair in confirmed for k in pair[:2]})
    return _family(runs[runs["seed"].isin(seeds)], confirmed, "confirm", paired, notes)


def _family(runs: pd.DataFrame, pairs: list[tuple[str, str, str]], family: str,
            spec: StatsSpec, notes: list[str]) -> pd.DataFrame | None:
    if not pairs:
        return None
    keys = {k for a, b, _ in pairs for k in (a, b)}
    try:
        out = stats.pairwise(runs[runs["key"].isin(keys)], test=spec.test,
                             correction=spec.correction, alpha=spec.alpha,
                             rng=spec.rng(), pairs=[(a, b) for a, b, _ in pairs])
    except ValueError as exc:  # e.g. zero spread, unmatched seeds for a paired test
        notes.append(f"{family} comparisons skipped: {exc}")
        return None
    out.insert(0, "question", [q for _, _, q in pairs])
    out.insert(0, "family", family)
    return add_power_notes(out, runs, spec)


def analyse(data: ReportData, spec: StatsSpec | None = None) -> Analysis:
    """The :class:`Analysis` of ``data`` (see the module docstring)."""
    spec = spec or stats_spec_of(data)
    runs, notes = analysis_runs(data.runs)
    viewpoints = viewpoint_table(runs, spec)
    thetas, phis = grid_axes(data, viewpoints)
    cells = grid_cells(viewpoints, thetas, phis) if thetas else pd.DataFrame()
    families = []
    if not cells.empty:
        families.append(_family(runs, grid_pairs(cells), "grid", spec, notes))
    if data.kind == "study":
        families.append(_study_family(data, runs, viewpoints, spec, notes))
    found = [f for f in families if f is not None]
    comparisons = pd.concat(found, ignore_index=True) if found else pd.DataFrame()
    claims = (agreement(cells, comparisons[comparisons["family"] == "grid"]
                        if not comparisons.empty else None, spec.alpha, runs, spec)
              if not cells.empty else pd.DataFrame())
    from vpopt.report.best_set import best_set
    from vpopt.report.claim_races import claim_races

    return Analysis(runs, viewpoints, comparisons, cells, claims, _bands(data, runs, spec),
                    spec, thetas, phis, notes + _sample_notes(viewpoints),
                    best_set(data, runs, viewpoints, spec.alpha, spec.rng()),
                    variance_summary(runs, spec.confidence, spec.alpha),
                    claim_races(runs, spec) if data.kind == "grid" and not claims.empty
                    else pd.DataFrame())


def stats_spec_of(data: ReportData) -> StatsSpec:
    """The grid file's ``[stats]`` table when there is one (and it is valid), else defaults."""
    values = data.config().get("stats") if data.grid_meta else None
    if not values:
        return StatsSpec()
    from vpopt.config import replace_checked

    try:
        return replace_checked(StatsSpec(), dict(values))
    except ValueError:  # a grid.json from another version: report with the defaults
        return StatsSpec()


def _bands(data: ReportData, runs: pd.DataFrame, spec: StatsSpec) -> pd.DataFrame:
    curves = analysis_curves(data.curves, runs)
    if curves.empty:
        return pd.DataFrame()
    seeds = curves.groupby(["key", "generation"])["seed"].transform("nunique")
    curves = curves[seeds >= 2]
    if curves.empty:
        return pd.DataFrame()
    return stats.learning_curve_bands(curves, confidence=spec.confidence)


def _sample_notes(viewpoints: pd.DataFrame) -> list[str]:
    notes = []
    single = int((viewpoints["n"] < 2).sum())
    if single:
        notes.append(f"{single} viewpoint(s) have a single run: listed without an interval "
                     "and left out of the tests")
    collapsed = int(viewpoints["collapsed"].sum())
    if collapsed:
        where = int((viewpoints["collapsed"] > 0).sum())
        notes.append(f"{collapsed} of {int(viewpoints['n'].sum())} runs at {where} "
                     "viewpoint(s) had a collapsed VAE: they score as image-blind and are "
                     "kept in every statistic (see the viewpoints table's collapsed column)")
    return notes


# --- power notes ---------------------------------------------------------------


def _seeds(difference: float, sd: float, alpha: float, power: float) -> int | None:
    """:func:`vpopt.stats.seeds_needed`, or ``None`` where no finite count exists."""
    if not (math.isfinite(difference) and math.isfinite(sd)) or sd <= 0 or difference == 0:
        return None
    try:
        return stats.seeds_needed(difference, sd, alpha=alpha, power=power)
    except ValueError:  # more than MAX_SEEDS: negligible relative to the spread
        return None


def power_note(row: dict[str, Any], needed: int | None, spec: StatsSpec) -> str:
    """One sentence on the row's power and the seeds its observed difference needs."""
    n = min(int(row["n_a"]), int(row["n_b"]))
    head = (f"power {float(row['power']):.2f} at the observed difference "
            f"{float(row['difference_estimate']):+.3g} with {n} seeds; ")
    if needed is None:
        return head + (f"more than {MAX_SEEDS} seeds per viewpoint would be needed: the "
                       "difference is negligible against the spread")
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
