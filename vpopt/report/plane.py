"""The objective over the pan/tilt plane: evaluated points and, for a study, the GP's mean.

For a study the surface is the search layer's own model: :class:`vpopt.search.gp.SphereGP`
(a Matern GP on the viewing direction's unit vector, so pan wraps around at 0/360) fitted
to the study's trials (each trial's value is the mean score of its seeds, as the search
saw it), on the study's search zone. Pan is drawn on [0, 360) whatever the study's pan
range; points outside the zone are masked. A grid has no model: only its points.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from vpopt.report.data import ReportData

PAN_STEP, TILT_STEPS = 2.0, 60
#: The drawn surface is rounded to this many decimals (score units). The GP's predictions
#: differ in the last few bits between CPUs (measured: at most 4e-15 between this
#: machine's AVX-512 and its AVX2/Haswell code paths), and the contour lines the SVG
#: stores moved with them, so a committed study plot would not rebuild byte for byte on
#: another machine. 1e-6 is far below what a plot can show.
SURFACE_DECIMALS = 6


@dataclass
class Surface:
    """A posterior-mean surface on a pan x tilt mesh (``mean`` NaN outside the zone)."""

    theta: np.ndarray
    phi: np.ndarray
    mean: np.ndarray
    sd: np.ndarray
    points: np.ndarray
    values: np.ndarray
    note: str
    #: ``best.json``'s ``worse_region`` record (:mod:`vpopt.decision.worse_region`), if any.
    worse: dict[str, Any] | None = None
    #: a multi-fidelity study's map checks (``stage = "check"``), fitted with the trials
    checks: np.ndarray | None = None


def trial_points(runs: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """``[theta, phi, radius]`` and the mean score of each search trial (or viewpoint)."""
    df = runs.copy()
    search = df[df["stage"] == "search"] if "stage" in df.columns else df
    if not search.empty:
        df = search
    has_trial = "trial" in df.columns and df["trial"].notna().any()
    by = ["trial"] if has_trial else ["key"]
    grouped = df.groupby(by, dropna=True).agg(theta=("theta", "first"), phi=("phi", "first"),
                                              radius=("radius", "first"),
                                              value=("score", "mean"))
    radius = grouped["radius"].fillna(grouped["radius"].median())
    points = np.column_stack([grouped["theta"], grouped["phi"], radius.fillna(1.8)])
    return points.astype(float), grouped["value"].to_numpy(dtype=float)


def _zone(data: ReportData, points: np.ndarray) -> Any:
    from vpopt.search.space import SearchSpace

    search = dict(data.config().get("search") or {})
    try:
        return SearchSpace(**search).zone() if search else SearchSpace(
            radius=float(np.median(points[:, 2]))).zone()
    except (TypeError, ValueError):  # an older or foreign best.json: fall back to defaults
        return SearchSpace(radius=float(np.median(points[:, 2]))).zone()


def posterior_surface(data: ReportData, runs: pd.DataFrame) -> Surface | None:
    """The study's GP posterior mean on the plane, or ``None`` (a grid, < 3 trials, no sklearn)."""
    if data.kind != "study":
        return None
    points, values = trial_points(runs)
    if len(values) < 3:
        return None
    try:
        from vpopt.search.gp import SphereGP
    except ImportError:  # scikit-learn missing: the plot shows the points only
        return None
    n_trials = len(values)
    checks, check_values = check_points(runs)
    points, values = np.vstack([points, checks]), np.append(values, check_values)
    zone = _zone(data, points)
    theta = np.arange(0.0, 360.0 + PAN_STEP / 2, PAN_STEP)
    phi = np.linspace(zone.tilt[0], zone.tilt[1], TILT_STEPS)
    tt, pp = np.meshgrid(theta, phi)
    radius = float(np.median(points[:, 2]))
    mesh = np.column_stack([tt.ravel(), pp.ravel(), np.full(tt.size, radius)])
    prior = screen_prior(data, zone)
    model = (SphereGP if prior is None else prior.model)(zone, random_state=0)
    model.fit(points, values)
    mean, sd = (np.round(a, SURFACE_DECIMALS) for a in model.predict(mesh))
    inside = np.array([zone.to_pan(t) is not None for t in mesh[:, 0]])
    mean = np.where(inside, mean, np.nan).reshape(tt.shape)
    sd = np.where(inside, sd, np.nan).reshape(tt.shape)
    with_checks = f" and {len(checks)} map checks" if len(checks) else ""
    note = (f"sphere-GP posterior mean over {n_trials} trials{with_checks} (each the mean "
            f"of its seeds){'' if prior is None else ' around the screen prior a + b s(x)'}"
            f", radius {radius:g} m")
    return Surface(tt, pp, mean, sd, points[:n_trials], values[:n_trials], note,
                   worse_region(data), checks if len(checks) else None)


def check_points(runs: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """``[theta, phi, radius]`` and the mean score of each map check (``stage = "check"``,
    :mod:`vpopt.decision.map_checks`); empty for every other study."""
    if "stage" not in runs.columns or not (runs["stage"] == "check").any():
        return np.zeros((0, 3)), np.zeros(0)
    g = runs[runs["stage"] == "check"].groupby("candidate", sort=True).agg(
        theta=("theta", "first"), phi=("phi", "first"), radius=("radius", "first"),
        value=("score", "mean"))
    return g[["theta", "phi", "radius"]].to_numpy(float), g["value"].to_numpy(float)


def screen_prior(data: ReportData, zone: Any) -> Any:
    """A multi-fidelity study's screen prior, rebuilt as the study built it (``screen.csv``'s
    per-point means, the study's seed and ``explore_lengthscale``), so the drawn surface
    is the model the search and the worse-region map used; ``None`` for other studies."""
    path = data.directory / "screen.csv"
    config = data.config()
    if not path.exists() or not (config.get("fidelities") or {}).get("screen"):
        return None
    from vpopt.search.config import sampler_seed_of
    from vpopt.search.prior import ScreenPrior

    table = pd.read_csv(path).groupby("point").agg(
        theta=("theta", "first"), phi=("phi", "first"), radius=("radius", "first"),
        score=("score", "mean")).sort_index()
    if len(table) < 3:
        return None
    return ScreenPrior.from_table(
        zone, table[["theta", "phi", "radius"]].to_numpy(float), table["score"].to_numpy(),
        random_state=sampler_seed_of(config.get("root_seed", 0)),
        lengthscale_deg=float((config.get("sampler") or {}).get("explore_lengthscale", 15.0)))


def recommendation(data: ReportData) -> tuple[float, float, float] | None:
    """The study's recommended viewpoint from ``best.json`` (theta, phi, radius)."""
    rec = (data.best or {}).get("recommendation") or {}
    vp = rec.get("viewpoint")
    if not vp:
        return None
    return float(vp["theta"]) % 360.0, float(vp["phi"]), float(vp.get("radius", 1.8))


def worse_region(data: ReportData) -> dict[str, Any] | None:
    """``best.json``'s ``worse_region`` record (the confirm stage writes it), or None."""
    record = (data.best or {}).get("worse_region")
    return record if isinstance(record, dict) and "cells" in record else None


def worse_region_text(record: dict[str, Any]) -> str:
    """The report's sentences for a ``worse_region`` record."""
    n = len(record.get("trials_inside") or [])
    noise = record.get("noise") or {}
    sd = f"sd {noise['trial_sd']:.2f}" if "trial_sd" in noise else "its sd"
    how = (f"each trial's noise measured from its seeds' spread ({sd})"
           if noise.get("model") == "measured" else
           f"the noise it learned from the trial values ({sd}), which can be too small, "
           'and the region then too large (docs/search.md, "The worse region")')
    text = (f"{record['share']:.1%} of the searched zone is worse than the recommendation "
            f"by more than {record['delta']:.3g} with posterior probability >= "
            f"{record['level']:g}; {n} trial{'' if n == 1 else 's'} "
            f"lie{'s' if n == 1 else ''} in it. Sphere GP with {how}; the region is "
            "hatched on the plane plot.")
    checks = record.get("checks") or []
    if checks:
        each = "; ".join(
            f"{c['label']} θ = {c['viewpoint']['theta']:.1f}°, φ = {c['viewpoint']['phi']:.1f}°"
            f" (screen {c['screen']:.3g}): {c['mean']:.3g} over {len(c['scores'])} seeds, "
            f"{'in' if c['worse'] else 'not in'} the region" for c in checks)
        text += (f" The map also fits {len(checks)} decision-rung checks placed after the "
                 f"decision where the screen is lowest, to measure the screen's scale "
                 f"there (they do not change the decision): {each}.")
    return text
