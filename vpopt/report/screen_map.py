"""A multi-fidelity study's screen map: the cheap rung over the whole searched zone.

Read from ``screen.csv`` (written by ``vpopt.study.screen``: one row per screen run),
averaged over its seeds per viewpoint and drawn as a pan/tilt scatter coloured by score,
the recommendation and the decision-rung trials on top, so a reader sees what the search
was steered by. The rung's name and version come from ``best.json``'s ``fidelities``. A
study without a screen has no ``screen.csv`` and the report draws nothing of this.
"""

from __future__ import annotations

from typing import Any

import pandas as pd
from matplotlib.figure import Figure

from vpopt.report.data import ReportData


def screen_table(data: ReportData) -> pd.DataFrame | None:
    """Mean screen score per viewpoint (theta, phi, radius, score, n), or ``None``."""
    path = data.directory / "screen.csv"
    if not path.exists():
        return None
    raw = pd.read_csv(path)
    if raw.empty:
        return None
    return (raw.groupby(["theta", "phi", "radius"], as_index=False)
            .agg(score=("score", "mean"), n=("score", "size")))


def screen_figure(data: ReportData, trials: pd.DataFrame, prov: Any,
                  recommended: tuple[float, float, float] | None) -> Figure | None:
    """The screen map, or ``None`` without a screen."""
    from vpopt.report.plots import finish

    table = screen_table(data)
    if table is None:
        return None
    fig = Figure(figsize=(7.5, 4.2))
    ax = fig.add_subplot()
    points = ax.scatter(table["theta"], table["phi"], c=table["score"], s=14,
                        cmap="viridis", linewidths=0)
    fig.colorbar(points, ax=ax, label="screen score (its own scale; higher is better)")
    if not trials.empty:
        ax.scatter(trials["theta"] % 360.0, trials["phi"], s=36, facecolors="none",
                   edgecolors="black", linewidths=1.0, label="decision-rung trials")
    if recommended is not None:
        ax.scatter([recommended[0]], [recommended[1]], marker="*", s=160, color="red",
                   edgecolors="black", label="recommendation")
    ax.set_xlim(0, 360)
    ax.set_xlabel("pan θ (degrees)")
    ax.set_ylabel("tilt φ (degrees)")
    ax.legend(loc="upper right", fontsize=7)
    rung = ((data.best or {}).get("fidelities") or {}).get("screen") or {}
    name = rung.get("objective", "the screen rung")
    title = f"Screen map: {name} (version {rung.get('version', '?')}), {len(table)} viewpoints"
    return finish(fig, prov, title)
