"""The report's figures (matplotlib, object-oriented: no pyplot state, no GUI backend).

Every ``*_figure`` function returns a :class:`matplotlib.figure.Figure` (or ``None`` when
there is nothing to draw) whose footer states the budget, the seeds, the machine and the
package versions (:class:`~vpopt.report.provenance.Provenance`). :func:`save_figure`
writes it as PNG and SVG. Figures:

- ``plane``: the objective over the pan/tilt plane (a study's GP mean, or a grid's points);
- ``forest``: the top viewpoints' intervals;
- ``curves_all`` / ``curves_theta`` / ``curves_phi``: learning curves like the paper's
  Figs. 7, 8 and 9 (mean over seeds and its 95% band at every logged generation);
- ``views``: renders of the recommended and the paper's best viewpoints (see
  :mod:`vpopt.report.views`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from vpopt.report.analysis import Analysis
from vpopt.report.plane import Surface
from vpopt.report.provenance import Provenance

FOOTER_PT = 6.5


def finish(fig: Figure, prov: Provenance, title: str = "") -> Figure:
    """Add the provenance footer (and a title), then lay the figure out around it."""
    footer = prov.footer(width=int(fig.get_figwidth() * 22))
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
        fig.savefig(path, dpi=120)
        out.append(path)
    return out


def _colors(keys: list[str]) -> dict[str, Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return {k: cmap(i % 10) for i, k in enumerate(keys)}


def plane_figure(a: Analysis, prov: Provenance, surface: Surface | None = None,
                 recommended: tuple[float, float, float] | None = None) -> Figure:
    """Mean score over pan (x, [0, 360), periodic) and tilt (y)."""
    fig = Figure(figsize=(8.0, 4.6))
    ax = fig.add_subplot()
    vp = a.viewpoints
    if surface is not None:
        cs = ax.contourf(surface.theta, surface.phi, surface.mean, levels=20, cmap="viridis")
        fig.colorbar(cs, ax=ax, label="posterior mean score")
        ax.scatter(surface.points[:, 0] % 360.0, surface.points[:, 1], c="white", s=14,
                   edgecolors="black", linewidths=0.5, label="evaluated trials")
        ax.set_title(surface.note, fontsize=8)
    else:
        sc = ax.scatter(vp["theta"], vp["phi"], c=vp["estimate"], cmap="viridis", s=260,
                        edgecolors="black", marker="s")
        fig.colorbar(sc, ax=ax, label="mean score over seeds")
        for r in vp.itertuples():
            ax.annotate(f"{r.label + ': ' if r.label else ''}{r.estimate:.2f}\nn={r.n}",
                        (r.theta, r.phi), textcoords="offset points", xytext=(0, 14),
                        ha="center", fontsize=7)
        ax.set_title("mean score of each evaluated viewpoint (no model: a fixed grid)",
                     fontsize=8)
    paper = vp[vp["label"] != ""]
    for r in paper.itertuples():
        ax.annotate(r.label, (r.theta, r.phi), fontsize=8, color="red", ha="right",
                    xytext=(-7, -3), textcoords="offset points")
    if recommended is not None:
        ax.scatter([recommended[0]], [recommended[1]], marker="*", s=260, c="red",
                   edgecolors="white", label="recommended", zorder=5)
    ax.set_xlim(0, 360)
    ax.set_xticks(np.arange(0, 361, 45))
    top = max(90.0, float(vp["phi"].max()) + 5)
    ax.set_ylim(0, min(top, 92.0))
    ax.set_xlabel("pan θ [°] (periodic: 360 = 0)")
    ax.set_ylabel("tilt φ [°]")
    if surface is not None or recommended is not None:
        ax.legend(loc="upper right", fontsize=7)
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
    ax.set_xlabel(f"mean score over seeds, {a.spec.confidence:.0%} t interval")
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
    return finish(fig, prov, "Camera views: recommended and the paper's best")
