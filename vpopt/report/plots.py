"""The report's figures (matplotlib, object-oriented: no pyplot state, no GUI backend).

Every ``*_figure`` function returns a :class:`matplotlib.figure.Figure` (or ``None`` when
there is nothing to draw) whose footer states the budget, the seeds, the machine and the
package versions (:class:`~vpopt.report.provenance.Provenance`). :func:`save_figure`
writes it as PNG and SVG. Figures:

- ``plane``: the objective over the pan/tilt plane (a study's GP mean, or a grid's points);
- ``forest``: the top viewpoints' intervals;
- ``curves_all`` / ``curves_theta`` / ``curves_phi``: learning curves like the paper's
  Figs. 7, 8 and 9 (mean over seeds and its 95% band at every logged generation);
- ``views``: renders of the recommended viewpoint, a study's confirm baseline and the
  paper's best (and, for a scene whose obstacles hide a target, a view from the hidden
  region: :mod:`vpopt.report.known_truth`). "Recommended" is a study's ``best.json``
  recommendation (the decided answer), or a grid's viewpoint with the highest mean
  score; "the paper's best" is Table III's winner (pan 90, tilt 30). All are rendered
  by :func:`vpopt.scene.contact_sheet.render_views` in the report's own scene, so what
  is shown is what the agent saw, at a larger size.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib import rc_context
from matplotlib.figure import Figure

from vpopt.report.analysis import Analysis
from vpopt.report.data import ReportData
from vpopt.report.paper import PAPER_BEST
from vpopt.report.plane import Surface, recommendation
from vpopt.report.provenance import Provenance
from vpopt.scene.viewpoint import DEFAULT_RADIUS, PAPER_GRID, Viewpoint

FOOTER_PT = 6.5
RENDER_SIZE = 256
log = logging.getLogger("vpopt.report")


def finish(fig: Figure, prov: Provenance, title: str = "") -> Figure:
    """Add the provenance footer (and a title), then lay the figure out around it."""
    footer = prov.footer(width=int(fig.get_figwidth() * 16))
    lines = footer.count("\n") + 1
    bottom = (lines * FOOTER_PT * 1.5 / 72 + 0.08) / fig.get_figheight()
    fig.text(0.01, 0.01, footer, fontsize=FOOTER_PT, va="bottom", ha="left", color="0.3")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, bottom, 1, 0.95 if title else 1))
    return fig


def save_figure(fig: Figure, plots_dir: Path, name: str) -> list[Path]:
    """``plots_dir/<name>.png`` and ``.svg``; their paths."""
    plots_dir.mkdir(parents=True, exist_ok=True)
    out = []
    for ext in ("png", "svg"):
        path = plots_dir / f"{name}.{ext}"
        # No date and fixed ids in the SVG, so a rebuilt report is byte-identical.
        with rc_context({"svg.hashsalt": "vpopt-report"}):
            fig.savefig(path, dpi=120, metadata={"Date": None} if ext == "svg" else None)
        out.append(path)
    return out


def _colors(keys: list[str]) -> dict[str, Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return {k: cmap(i % 10) for i, k in enumerate(keys)}


def grid_heatmap_figure(a: Analysis, prov: Provenance) -> Figure:
    """A grid's mean scores as Table III lays them out: pan across, tilt down."""
    fig = Figure(figsize=(1.9 * len(a.thetas) + 2.4, 1.2 * len(a.phis) + 1.9))
    ax = fig.add_subplot()
    m = np.full((len(a.phis), len(a.thetas)), np.nan)
    for c in a.cells.to_dict(orient="records"):
        i, j = a.phis.index(c["phi"]), a.thetas.index(c["theta"])
        m[i, j] = c["estimate"] if c["n"] > 0 else np.nan
        text = "not run" if c["n"] == 0 else (
            f"{(c.get('label') or '') + ': ' if c.get('label') else ''}{c['estimate']:.3f}\n"
            f"[{c.get('low', np.nan):.2f}, {c.get('high', np.nan):.2f}] n={c['n']}")
        ax.text(j, i, text, ha="center", va="center", fontsize=7,
                fontweight="bold" if c["best_tilt"] else "normal",
                bbox={"facecolor": "white", "alpha": 0.7, "lw": 0})
    im = ax.imshow(m, cmap="viridis", aspect="auto")
    fig.colorbar(im, ax=ax, label="mean score over seeds")
    ax.set_xticks(range(len(a.thetas)), [f"θ = {t:g}°" for t in a.thetas])
    ax.set_yticks(range(len(a.phis)), [f"φ = {p:g}°" for p in a.phis])
    ax.set_xlabel("pan")
    ax.set_ylabel("tilt")
    _mark_best_set(ax, a)
    return finish(fig, prov, "Mean score over the grid (bold: the better tilt per pan)")


def _mark_best_set(ax: Any, a: Analysis) -> None:
    """Outline the grid cells that are as good as the best (orange)."""
    from matplotlib.patches import Rectangle

    keys = {m["key"] for m in (a.best_set or {}).get("members", [])}
    for c in a.cells.to_dict(orient="records"):
        if c["key"] in keys:
            i, j = a.phis.index(c["phi"]), a.thetas.index(c["theta"])
            ax.add_patch(Rectangle((j - 0.48, i - 0.48), 0.96, 0.96, fill=False, lw=2.2,
                                   edgecolor="orange"))
    if keys:
        ax.set_xlabel(f"pan (orange: as good as the best, familywise alpha "
                      f"{a.best_set['alpha']:g})")


def _mark_paper_grid(ax: Any) -> None:
    """The paper's six viewpoints (Table I), evaluated or not: red crosses with letters."""
    ax.scatter([t for _, t, _ in PAPER_GRID], [p for _, _, p in PAPER_GRID], marker="x",
               c="red", s=28, linewidths=1.2, zorder=3, label="paper's six (Table I)")
    for label, theta, phi in PAPER_GRID:
        ax.annotate(label, (theta, phi), fontsize=8, color="red", ha="right",
                    xytext=(-5, 3), textcoords="offset points")


def _plane_axes(ax: Any, a: Analysis, recommended: tuple[float, float, float] | None,
                legend: bool) -> None:
    """What every plane panel shows on top of its colours, and the periodic pan axis."""
    _mark_paper_grid(ax)
    if a.best_set:
        ms = a.best_set["members"]
        ax.scatter([m["theta"] for m in ms], [m["phi"] for m in ms], marker="o", s=170,
                   facecolors="none", edgecolors="orange", linewidths=1.8, zorder=4,
                   label=f"as good as the best (alpha {a.best_set['alpha']:g})")
    if recommended is not None:
        ax.scatter([recommended[0]], [recommended[1]], marker="*", s=260, c="red",
                   edgecolors="white", label="recommended", zorder=5)
    ax.set_xlim(0, 360)
    ax.set_xticks(np.arange(0, 361, 45))
    ax.set_ylim(0, 90)
    ax.set_xlabel("pan θ [°] (periodic: 360 = 0)")
    ax.set_ylabel("tilt φ [°]")
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize=7)


def _surface_panel(fig: Figure, ax: Any, surface: Surface, values: np.ndarray,
                   label: str, cmap: str) -> None:
    cs = ax.contourf(surface.theta, surface.phi, values, levels=20, cmap=cmap)
    fig.colorbar(cs, ax=ax, label=label)
    ax.scatter(surface.points[:, 0] % 360.0, surface.points[:, 1], c="white", s=14,
               edgecolors="black", linewidths=0.5, label="evaluated trials")
    if surface.checks is not None:  # a multi-fidelity study's map checks
        ax.scatter(surface.checks[:, 0] % 360.0, surface.checks[:, 1], c="white", s=40,
                   marker="D", edgecolors="black", linewidths=0.8,
                   label="map checks (decision rung, where the screen is lowest)")


def _worse_region(ax: Any, record: dict[str, Any], legend: bool, color: str) -> None:
    """Hatch ``record``'s flagged cells in ``color`` (pan wraps: a cell past 360 is drawn
    at both ends) and ring the trials inside it."""
    from matplotlib.patches import Rectangle

    for lo, hi, bottom, top in record.get("cells", []):
        start = float(lo) % 360.0
        for x in (start, start - 360.0):  # the copy left of 0 shows a cell crossing 360
            if x + (hi - lo) > 0.0:
                ax.add_patch(Rectangle((x, bottom), hi - lo, top - bottom, fill=False,
                                       hatch="////", lw=0, edgecolor=color, zorder=2))
    if legend:  # a proxy: the hatch alone would be invisible on the legend's white
        ax.add_patch(Rectangle((0, 0), 0, 0, facecolor="0.45", edgecolor="white",
                               hatch="////", lw=0, label=(
                                   f"worse than recommended by > {record['delta']:.3g} "
                                   f"(P >= {record['level']:g})")))
    inside = record.get("trials_inside") or []
    if inside:
        ax.scatter([t["theta"] % 360.0 for t in inside], [t["phi"] for t in inside],
                   marker="s", s=60, facecolors="none", edgecolors="red", linewidths=1.2,
                   zorder=4, label="trials in that region" if legend else None)


def plane_figure(a: Analysis, prov: Provenance, surface: Surface | None = None,
                 recommended: tuple[float, float, float] | None = None,
                 truth: Any = None) -> Figure:
    """Score over pan (x, [0, 360), periodic) and tilt (y); a grid's heatmap.

    A study's figure has two panels on the same axes: the GP's posterior mean, and its
    uncertainty (the latent posterior sd: where the model has not looked). ``truth`` (a
    :class:`~vpopt.report.known_truth.KnownTruth`, for a scene whose obstacles hide a
    target) dashes the hidden region's outline on both.
    """
    if surface is None and not a.cells.empty and recommended is None:
        return grid_heatmap_figure(a, prov)
    if surface is None:
        fig = Figure(figsize=(8.0, 4.6))
        ax = fig.add_subplot()
        vp = a.viewpoints
        sc = ax.scatter(vp["theta"], vp["phi"], c=vp["estimate"], cmap="viridis", s=40,
                        edgecolors="black")
        fig.colorbar(sc, ax=ax, label="mean score over seeds")
        ax.set_title("mean score of each evaluated viewpoint", fontsize=8)
        _plane_axes(ax, a, recommended, legend=True)
        return finish(fig, prov)
    fig = Figure(figsize=(8.0, 8.4))
    top, bottom = fig.subplots(2, 1)
    _surface_panel(fig, top, surface, surface.mean, "posterior mean score", "viridis")
    top.set_title(surface.note, fontsize=8)
    if surface.worse is not None:  # only when best.json has the map: else as before
        _worse_region(top, surface.worse, True, "white")
    if truth is not None:  # only for a scene whose obstacles hide a target
        from vpopt.report.known_truth import draw_outline

        draw_outline(top, truth, True, "cyan")
    _plane_axes(top, a, recommended, legend=True)
    _surface_panel(fig, bottom, surface, surface.sd, "posterior sd (latent)", "magma")
    if surface.worse is not None:
        _worse_region(bottom, surface.worse, False, "0.25")
    if truth is not None:
        draw_outline(bottom, truth, False, "cyan")
    bottom.set_title("its uncertainty: the posterior sd of the mean score, noise removed",
                     fontsize=8)
    _plane_axes(bottom, a, recommended, legend=False)
    return finish(fig, prov)


def forest_figure(a: Analysis, prov: Provenance, top: int = 12) -> Figure:
    """The top viewpoints' mean scores with their intervals, best at the top."""
    vp = a.viewpoints.head(top).iloc[::-1]
    fig = Figure(figsize=(7.5, 1.2 + 0.36 * len(vp)))
    ax = fig.add_subplot()
    y = np.arange(len(vp))
    rated = vp["n"] >= 2
    lo = (vp["estimate"] - vp["low"]).where(rated, 0.0)
    hi = (vp["high"] - vp["estimate"]).where(rated, 0.0)
    ax.errorbar(vp["estimate"], y, xerr=[lo, hi], fmt="o", color="black", capsize=3)
    ax.set_yticks(y)
    ax.set_yticklabels([f"{r.key}{' (' + r.label + ')' if r.label else ''}  n={r.n}"
                        for r in vp.itertuples()], fontsize=8)
    from vpopt.report.tables import methods_text

    ax.set_xlabel(f"mean score over seeds, {a.spec.confidence:.0%} "
                  f"{methods_text(vp['method'])} interval")
    ax.grid(axis="x", alpha=0.3)
    return finish(fig, prov, f"Top {len(vp)} viewpoints")


def _band(ax: Any, g: pd.DataFrame, color: Any, label: str, style: str = "-") -> None:
    ax.plot(g["generation"], g["mean"], style, color=color, label=label, lw=1.4)
    ax.fill_between(g["generation"], g["low"], g["high"], color=color, alpha=0.2, lw=0)


def _axes_labels(ax: Any, a: Analysis) -> None:
    ax.set_xlabel("generation")
    ax.set_ylabel(f"reward (mean, {a.spec.confidence:.0%} band)")
    ax.grid(alpha=0.3)


def curves_all_figure(a: Analysis, prov: Provenance, top: int = 8) -> Figure | None:
    """Fig. 7: every viewpoint's learning curve (a study: the top ``top`` by mean score)."""
    if a.bands.empty:
        return None
    keys = [k for k in a.viewpoints["key"] if k in set(a.bands["key"])][:top]
    colors = _colors(keys)
    fig = Figure(figsize=(7.5, 4.5))
    ax = fig.add_subplot()
    for key in keys:
        g = a.bands[a.bands["key"] == key]
        style = "-" if g["phi"].iloc[0] <= min(a.phis or [g["phi"].iloc[0]]) else "--"
        _band(ax, g, colors[key], key, style)
    _axes_labels(ax, a)
    ax.legend(fontsize=7, ncol=2)
    return finish(fig, prov, "Learning curves of all viewpoints (cf. paper Fig. 7)")


def _compare_figure(a: Analysis, prov: Provenance, fixed: str, varied: str,
                    title: str) -> Figure | None:
    if a.bands.empty or a.cells.empty:
        return None
    bands = a.bands[a.bands["key"].isin(set(a.cells["key"]))]  # the grid's cells only
    if bands.empty:
        return None
    values = sorted(set(bands[fixed]))
    fig = Figure(figsize=(4.2 * len(values), 4.0))
    axes = fig.subplots(1, len(values), squeeze=False, sharey=True)[0]
    levels = sorted(set(bands[varied]))
    colors = _colors([str(v) for v in levels])
    for ax, value in zip(axes, values, strict=True):
        part = bands[bands[fixed] == value]
        for level in levels:
            g = part[part[varied] == level]
            if not g.empty:
                sym = "θ" if varied == "theta" else "φ"
                _band(ax, g, colors[str(level)], f"{sym} = {level:g}°")
        ax.set_title(f"{'φ' if fixed == 'phi' else 'θ'} = {value:g}°", fontsize=9)
        _axes_labels(ax, a)
        ax.legend(fontsize=7)
    return finish(fig, prov, title)


def curves_theta_figure(a: Analysis, prov: Provenance) -> Figure | None:
    """Fig. 8: at each tilt, the pans compared."""
    return _compare_figure(a, prov, "phi", "theta", "Comparison of θ at fixed φ (cf. Fig. 8)")


def curves_phi_figure(a: Analysis, prov: Provenance) -> Figure | None:
    """Fig. 9: at each pan, the tilts compared."""
    return _compare_figure(a, prov, "theta", "phi", "Comparison of φ at fixed θ (cf. Fig. 9)")


def views_figure(images: list[np.ndarray], labels: list[str], prov: Provenance) -> Figure:
    """Rendered camera views side by side, one labelled panel each."""
    fig = Figure(figsize=(3.4 * len(images), 3.9))
    axes = fig.subplots(1, len(images), squeeze=False)[0]
    for ax, image, label in zip(axes, images, labels, strict=True):
        ax.imshow(image, interpolation="nearest")
        ax.set_title(label, fontsize=8)
        ax.axis("off")
    return finish(fig, prov, "Camera views, as the agent sees them (enlarged)")


# --- camera views --------------------------------------------------------------


def _study_baseline(data: ReportData) -> Viewpoint | None:
    vp = ((data.best or {}).get("baseline") or {}).get("viewpoint")
    if not vp:
        return None
    return Viewpoint(float(vp["theta"]), float(vp["phi"]),
                     float(vp.get("radius", DEFAULT_RADIUS)))


def view_targets(data: ReportData, a: Analysis) -> list[tuple[str, Viewpoint]]:
    """``(label, viewpoint)``: the recommended, a study's baseline and its model's argmax
    (the search's pick before confirmation), and the paper's best.

    One panel per distinct viewpoint: when the answer is the baseline, or the baseline is
    the paper's best, their labels are joined on one panel.
    """
    rec = recommendation(data)
    best = a.best
    radius = DEFAULT_RADIUS
    if rec is not None:
        ours = Viewpoint(*rec)
        what = "recommended (study)"
    elif best is not None:
        radius = float(best["radius"]) if np.isfinite(best.get("radius", np.nan)) else radius
        ours = Viewpoint(best["theta"], best["phi"], radius)
        what = f"best mean score (n={int(best['n'])})"
    else:
        return []
    targets = [(f"ours, {what}", ours)]
    from vpopt.report.known_truth import report_truth

    truth = report_truth(data)  # a scene whose obstacles hide a target: a view from there
    if truth is not None:
        theta, phi, hidden = truth.hidden_view()
        targets.append((f"hidden region ({', '.join(hidden)} hidden)",
                        Viewpoint(theta, phi, truth.radius)))
    baseline = _study_baseline(data) if rec is not None else None
    if baseline is not None:
        targets.append(("the study's baseline", baseline))
    argmax = ((data.best or {}).get("model_argmax") or {}).get("viewpoint")
    if rec is not None and argmax:  # what the search pointed to, before confirmation
        targets.append(("the model's argmax", Viewpoint(
            float(argmax["theta"]), float(argmax["phi"]), float(argmax.get("radius", radius)))))
    targets.append(("paper's best (Table III)", Viewpoint(PAPER_BEST[0], PAPER_BEST[1],
                                                          ours.radius)))
    panels: list[tuple[list[str], Viewpoint]] = []
    for label, vp in targets:
        same = next((p for p in panels if p[1].angular_distance(vp) < 1e-6), None)
        if same is None:
            panels.append(([label], vp))
        else:
            same[0].append(label)
    return [(" = ".join(labels) + f":\nθ={vp.theta:.1f}° φ={vp.phi:.1f}°", vp)
            for labels, vp in panels]


def _scene(data: ReportData) -> Any:
    from vpopt.report.known_truth import scene_of

    return scene_of(data)


def render_targets(data: ReportData, a: Analysis) -> tuple[list[np.ndarray], list[str]]:
    """The rendered images and their labels (empty if the scene cannot be rendered)."""
    targets = view_targets(data, a)
    if not targets:
        return [], []
    try:
        from vpopt.scene.contact_sheet import render_views

        images = render_views([vp for _, vp in targets], _scene(data), RENDER_SIZE)
    except Exception as exc:  # noqa: BLE001 - a missing renderer must not sink the report
        log.warning("report %s: views not rendered (%s: %s)", data.name,
                    type(exc).__name__, exc)
        return [], []
    return images, [label for label, _ in targets]
