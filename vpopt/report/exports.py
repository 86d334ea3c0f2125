"""Machine-readable exports of an :class:`~vpopt.report.analysis.Analysis`.

- ``viewpoints.csv`` / ``viewpoints.json``: one row per viewpoint (``VIEWPOINT_COLUMNS``:
  estimate, interval, method, n, collapsed runs and their rate, seeds, normalised score,
  the paper's value);
  the JSON also carries the report's provenance and ``variance_share`` (the share of the
  score's variance the viewpoint explains, :mod:`vpopt.report.variance`).
- ``comparisons.csv``: every test (``COMPARISON_COLUMNS`` first): statistic, p, corrected
  p, effect sizes with intervals, power and the seeds-needed note.
- ``table3.csv`` and ``agreement.csv`` when the report has a Table III layout.
- ``selection.csv`` when a study's confirm stage ran the select rule: one row per
  contestant (seeds, mean, when it was eliminated).

Every CSV table ends with ``budget`` and ``machine`` columns (the report's provenance).
- ``table.tex``: Table III (ours, then the paper's) for a paper, or the top viewpoints.

Every file is written atomically (``vpopt.atomic``: a temporary name, fsync, ``os.replace``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pandas as pd

from vpopt.atomic import write_text_atomic
from vpopt.report import tables as T
from vpopt.report.analysis import Analysis
from vpopt.report.data import ReportData
from vpopt.report.selection import selection_frame

VIEWPOINT_COLUMNS = [
    "rank", "key", "label", "theta", "phi", "radius", "n", "collapsed", "collapse_rate",
    "estimate", "low", "high",
    "confidence", "method", "warning", "median", "iqm", "std", "normalised_estimate",
    "normalised_low", "normalised_high", "paper", "seeds"]
COMPARISON_COLUMNS = [
    "family", "question", "a", "b", "test", "statistic", "p_value", "p_adjusted",
    "correction", "significant", "difference_estimate", "difference_low", "difference_high",
    "difference_confidence", "difference_method", "hedges_g", "hedges_g_low",
    "hedges_g_high", "prob_improvement", "cliffs_delta", "n_a", "n_b", "power",
    "min_detectable_difference", "underpowered", "pooled_sd", "planning_alpha",
    "seeds_needed", "power_note"]


def write_text(path: Path, text: str) -> Path:
    return write_text_atomic(path, text)


def write_frame(path: Path, frame: pd.DataFrame) -> Path:
    return write_text(path, frame.to_csv(index=False))


def _ordered(frame: pd.DataFrame, first: list[str]) -> pd.DataFrame:
    if frame.empty:
        return pd.DataFrame(columns=first)
    cols = [c for c in first if c in frame.columns]
    return frame[cols + [c for c in frame.columns if c not in cols]]


def _clean(value: Any) -> Any:
    """JSON-safe scalars: NaN and pandas' NA become ``None``, numpy scalars Python ones."""
    if value is None or value is pd.NA:
        return None
    if hasattr(value, "item") and not isinstance(value, str):
        value = value.item()
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def _seed_list(text: Any) -> list[Any]:
    out = []
    for s in str(text).split(","):
        s = s.strip()
        if s:
            out.append(int(s) if s.lstrip("-").isdigit() else s)
    return out


def viewpoint_records(a: Analysis) -> list[dict[str, Any]]:
    frame = _ordered(a.viewpoints, VIEWPOINT_COLUMNS)
    records = []
    for row in frame.to_dict(orient="records"):
        rec = {k: _clean(v) for k, v in row.items()}
        rec["seeds"] = _seed_list(row.get("seeds", ""))
        records.append(rec)
    return records


def _stamped(frame: pd.DataFrame, data: ReportData) -> pd.DataFrame:
    """``frame`` with the provenance columns every CSV table carries: budget and machine."""
    out = frame.copy()
    if not out.empty:
        out["budget"] = data.provenance.budget
        out["machine"] = data.provenance.machine_text()
    return out


def write_csv(data: ReportData, a: Analysis) -> list[Path]:
    out = [write_frame(data.directory / "viewpoints.csv",
                       _stamped(_ordered(a.viewpoints, VIEWPOINT_COLUMNS), data)),
           write_frame(data.directory / "comparisons.csv",
                       _stamped(_ordered(a.comparisons, COMPARISON_COLUMNS), data))]
    race = selection_frame(data.best)
    if not race.empty:
        out.append(write_frame(data.directory / "selection.csv", _stamped(race, data)))
    if not a.cells.empty:
        out.append(write_frame(data.directory / "table3.csv", _stamped(a.cells, data)))
        out.append(write_frame(data.directory / "agreement.csv", _stamped(a.claims, data)))
    if not a.races.empty:
        out.append(write_frame(data.directory / "races.csv", _stamped(a.races, data)))
    return out


def write_json(data: ReportData, a: Analysis) -> list[Path]:
    doc = {"name": data.name, "kind": data.kind, "provenance": data.provenance.to_dict(),
           "stats": {"interval": f"{T.methods_text(a.viewpoints['method'])}, "
                                 f"{a.spec.confidence:g}", "test": a.spec.test,
                     "correction": a.spec.correction, "alpha": a.spec.alpha,
                     "seed": a.spec.seed},
           "variance_share": ({k: _clean(v) for k, v in a.variance.items()}
                              if a.variance else None),
           "viewpoints": viewpoint_records(a)}
    text = json.dumps(doc, indent=2, default=str, allow_nan=False)
    return [write_text(data.directory / "viewpoints.json", text + "\n")]


def _tex_header(data: ReportData) -> str:
    prov = data.provenance
    lines = [f"% vpopt report {data.name} ({data.kind}); requires \\usepackage{{booktabs}}",
             f"% budget: {prov.budget_text()}", f"% seeds: {prov.seeds_text()}",
             f"% machine: {prov.machine_text()}", f"% versions: {prov.versions_text()}"]
    return "\n".join(lines) + "\n"


def write_tex(data: ReportData, a: Analysis) -> list[Path]:
    prov = data.provenance
    stamp = f" Budget {prov.budget}; {prov.seeds_text()}; {prov.machine_text()}"
    parts = [_tex_header(data)]
    if not a.cells.empty:
        ours, paper = T.table3_ours(a), T.table3_paper()
        ours.caption += "." + stamp
        parts += [T.to_latex(ours, "tab:table3-ours"), T.to_latex(paper, "tab:table3-paper")]
    else:
        top = T.viewpoints_table(a, top=10)
        top.caption += "." + stamp
        parts.append(T.to_latex(top, "tab:viewpoints"))
    return [write_text(data.directory / "table.tex", "\n".join(parts))]
