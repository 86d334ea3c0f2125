"""``build_report(directory, formats)``: what ``vpopt report`` (and ``vpopt grid``) writes.

Order: read the directory (:func:`~vpopt.report.data.load_report`), compute every number
once (:func:`~vpopt.report.analysis.analyse`), draw the plots (PNG and SVG under
``plots/``), then write the requested formats:

=======  ==========================================================================
md       ``summary.md`` (links ``plots/*.png``)
html     ``summary.html`` (self-contained: plots embedded as base64 PNG)
csv      ``viewpoints.csv``, ``comparisons.csv`` (+ ``table3.csv``, ``agreement.csv``)
json     ``viewpoints.json`` (+ ``known_truth.json``: :mod:`~vpopt.report.known_truth`)
tex      ``table.tex``
=======  ==========================================================================

A plot that cannot be drawn (no learning curves, no renderer) is left out and noted; a
bad directory or format is a ``ValueError``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vpopt.report.analysis import Analysis, analyse
from vpopt.report.data import ReportData, load_report
from vpopt.stats import StatsSpec

FORMATS = ("md", "html", "csv", "json", "tex")
log = logging.getLogger("vpopt.report")


def parse_formats(text: str) -> tuple[str, ...]:
    """``"md,html"`` -> ``("md", "html")``; ``ValueError`` naming unknown formats."""
    items = tuple(dict.fromkeys(s.strip().lower() for s in str(text).split(",") if s.strip()))
    bad = [s for s in items if s not in FORMATS]
    if bad or not items:
        raise ValueError(f"--format: unknown format(s) {bad or [text]}; allowed: "
                         f"{', '.join(FORMATS)} (comma-separated)")
    return items


@dataclass
class ReportFiles:
    """What :func:`build_report` wrote, by format (``plots`` maps names to PNG/SVG)."""

    directory: Path
    files: dict[str, list[Path]] = field(default_factory=dict)
    plots: dict[str, list[Path]] = field(default_factory=dict)
    analysis: Analysis | None = None
    notes: list[str] = field(default_factory=list)

    def main_files(self) -> list[Path]:
        return [p for paths in self.files.values() for p in paths]


def make_plots(data: ReportData, a: Analysis, renders: bool = True) -> tuple[dict, list]:
    """Draw and save every plot; ``({name: [png, svg]}, notes)``."""
    from vpopt.report import plots
    from vpopt.report.known_truth import report_truth
    from vpopt.report.plane import posterior_surface, recommendation

    notes: list[str] = []
    prov = data.provenance
    try:
        surface = posterior_surface(data, a.runs)
    except Exception as exc:  # noqa: BLE001 - a GP fit failure leaves the points plot
        notes.append(f"no posterior surface: {type(exc).__name__}: {exc}")
        surface = None
    figures: dict[str, Any] = {
        "plane": lambda: plots.plane_figure(a, prov, surface, recommendation(data),
                                            report_truth(data)),
        "forest": lambda: plots.forest_figure(a, prov),
        "curves_all": lambda: plots.curves_all_figure(a, prov),
        "curves_theta": lambda: plots.curves_theta_figure(a, prov),
        "curves_phi": lambda: plots.curves_phi_figure(a, prov),
    }
    if (data.directory / "screen.csv").exists():
        from vpopt.report.screen_map import screen_figure

        search = data.runs[data.runs["stage"] == "search"] if "stage" in data.runs else data.runs
        figures["screen"] = lambda: screen_figure(
            data, search.drop_duplicates(["theta", "phi"]), prov, recommendation(data))
    if renders:
        figures["views"] = lambda: _views(data, a)
    saved: dict[str, list[Path]] = {}
    for name, make in figures.items():
        fig = make()
        if fig is None:
            notes.append(f"plot {name} left out: nothing to draw")
            continue
        saved[name] = plots.save_figure(fig, data.plots_dir, name)
    return saved, notes


def _views(data: ReportData, a: Analysis) -> Any:
    from vpopt.report.plots import render_targets, views_figure

    images, labels = render_targets(data, a)
    return views_figure(images, labels, data.provenance) if images else None


def build_report(directory: str | Path, formats: tuple[str, ...] = FORMATS, *,
                 stats: StatsSpec | None = None, renders: bool = True,
                 plots: bool = True) -> ReportFiles:
    """Write the report of ``directory`` in ``formats``; see the module docstring."""
    from vpopt.report import exports
    from vpopt.report.document import document, html_page, markdown
    from vpopt.report.known_truth import report_truth, write_truth

    data = load_report(directory)
    a = analyse(data, stats)
    out = ReportFiles(data.directory, analysis=a)
    if plots:
        out.plots, out.notes = make_plots(data, a, renders)
    a.notes.extend(out.notes)
    sections = document(data, a, out.plots)
    title = f"vpopt {data.kind} report: {data.name}"
    if "md" in formats:
        out.files["md"] = [exports.write_text(data.directory / "summary.md",
                                              markdown(title, sections))]
    if "html" in formats:
        out.files["html"] = [exports.write_text(data.directory / "summary.html",
                                                html_page(title, sections, data.plots_dir))]
    if "csv" in formats:
        out.files["csv"] = exports.write_csv(data, a)
    if "json" in formats:
        out.files["json"] = exports.write_json(data, a)
        if (truth := report_truth(data)) is not None:  # obstacles hide a target: issue 23
            out.files["json"].append(write_truth(data.directory, truth))
    if "tex" in formats:
        out.files["tex"] = exports.write_tex(data, a)
    for note in out.notes:
        log.info("report %s: %s", data.name, note)
    return out
