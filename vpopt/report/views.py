"""Renders of the recommended viewpoint and the paper's best, side by side.

"Recommended" is a study's ``best.json`` recommendation, or a grid's viewpoint with the
highest mean score; "the paper's best" is Table III's winner, pan 90 and tilt 30 degrees.
Both are rendered with :func:`vpopt.scene.contact_sheet.render_views` in the report's
own scene (``SceneConfig`` from its grid or study file), so what is shown is what the
agent saw, at a larger size.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from vpopt.report.analysis import Analysis
from vpopt.report.data import ReportData
from vpopt.report.paper import PAPER_BEST
from vpopt.report.plane import recommendation
from vpopt.scene.viewpoint import DEFAULT_RADIUS, Viewpoint

log = logging.getLogger("vpopt.report")
RENDER_SIZE = 256


def view_targets(data: ReportData, a: Analysis) -> list[tuple[str, Viewpoint]]:
    """``(label, viewpoint)`` of the recommended and the paper's best viewpoints."""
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
    paper = Viewpoint(PAPER_BEST[0], PAPER_BEST[1], ours.radius)
    same = abs(ours.angular_distance(paper)) < 1e-6
    return [(f"ours, {what}:\nθ={ours.theta:.1f}° φ={ours.phi:.1f}°", ours),
            (f"paper's best (Table III){' = ours' if same else ''}:\n"
             f"θ={paper.theta:g}° φ={paper.phi:g}°", paper)]


def _scene(data: ReportData) -> Any:
    from vpopt.scene.config import SceneConfig

    values = data.config().get("scene")
    try:
        return SceneConfig.from_dict(values) if values else SceneConfig()
    except (TypeError, ValueError):
        return SceneConfig()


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
