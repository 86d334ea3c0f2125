"""The known truth of a scene whose obstacles hide targets, against the study's worse region.

The scene's geometry says where a view cannot see what the task needs: ray cast
(:mod:`vpopt.scene.visibility`: a target is hidden when its centre leaves the image or
all five rays to it hit the arm at home or an obstacle) from the centre of every cell of
the worse-region map's own grid (``best.json``'s ``worse_region``: ``n_pan x n_tilt``
cells over the searched zone, at the recommendation's radius; without a map, the same
default grid over the study's zone). Each cell is one of:

- **hidden**: an obstacle hides at least one target that the same scene without its
  obstacles shows (:func:`~vpopt.scene.visibility.obstacle_hidden_mask`'s rule: what the
  arm alone hides is not counted);
- **clear**: the view sees every target (in the image, nothing in the way);
- neither: the arm alone hides a target (or one leaves the image) and no obstacle adds one.

With ``W`` the map's flagged cells and ``|.|`` area on the sphere (a cell's
``d_pan (sin tilt_hi - sin tilt_lo)``, the weights of the map's own ``share``)::

    coverage_of_hidden        = |W & hidden| / |hidden|
    false_flag_share_of_clear = |W & clear|  / |clear|

The known-truth targets (issue 23): coverage >= 0.8 of the core (``TARGET_REGION``: the
cells where the obstacles hide the most targets at once, where the construction check
measured the gap; the whole hidden region's coverage is given beside it) and false flags
<= 0.05. Only a
study's report whose scene has an obstacle hiding a target somewhere on the grid gets the
section, the plane plot's outline, the hidden-region render and ``known_truth.json``;
every other report is what it was (no ray cast runs for a scene without obstacles).
"""

from __future__ import annotations

import functools
import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vpopt.report.data import ReportData

TARGETS = {"coverage_at_least": 0.8, "false_flag_at_most": 0.05}
#: where the coverage target applies: the issue asks for 80% of the hidden area "where the
#: measured gap exceeds delta", and the gap was measured where the obstacles hide every
#: target (reports/occluded-wall-check: 10.70, 6.9 delta). Hiding the two right targets
#: only cost 2.16 [-1.06, 5.15] (reports/occluded-check), not shown to exceed delta.
TARGET_REGION = ("the core: the cells where the obstacles hide the most targets at once "
                 "(every target, on occluded-wall), where the construction check measured "
                 "the gap (reports/occluded-wall-check)")
RULE = ("hidden: an obstacle hides at least one target that the scene without obstacles "
        "shows; clear: the view sees every target; ray cast from each cell's centre view")
log = logging.getLogger("vpopt.report")


@dataclass(frozen=True, eq=False)
class KnownTruth:
    """The hidden and clear cells of a grid (``(n_tilt, n_pan)`` arrays; module doc)."""

    pan_edges: np.ndarray
    tilt_edges: np.ndarray
    radius: float
    area: np.ndarray
    hidden_by: np.ndarray  # (n_tilt, n_pan, n_targets): an obstacle hides that target
    clear: np.ndarray
    target_names: tuple[str, ...]
    obstacles: tuple[str, ...]
    worse: dict[str, Any] | None
    flagged: np.ndarray | None
    #: the recommended view: ``theta``, ``phi``, ``radius``, the targets it does not see
    #: (``targets_unseen``) and those the obstacles hide (``targets_hidden_by_obstacles``)
    recommended: dict[str, Any] | None = None

    @property
    def hidden(self) -> np.ndarray:
        return self.hidden_by.any(axis=2)

    @property
    def periodic(self) -> bool:
        return bool(self.pan_edges[-1] - self.pan_edges[0] >= 360.0 - 1e-9)

    def share(self, mask: np.ndarray, of: np.ndarray | None = None) -> float:
        """Area of ``mask`` (within ``of``) over the area of ``of`` (the whole grid)."""
        of = np.ones_like(mask) if of is None else of
        total = self.area[of].sum()
        return float(self.area[mask & of].sum() / total) if total > 0 else float("nan")

    def hidden_view(self) -> tuple[float, float, tuple[str, ...]]:
        """The cell hiding the most targets nearest the hidden region's centre (its circular
        mean pan and mean tilt, area-weighted): its pan, tilt and the targets hidden."""
        pan, tilt = _centres(self.pan_edges), _centres(self.tilt_edges)
        w = self.area * self.hidden
        turn = np.exp(1j * np.radians(pan))
        mid_pan = np.degrees(np.angle((w * turn).sum()))
        mid_tilt = (w.sum(axis=1) * tilt).sum() / w.sum()
        d_pan = (pan - mid_pan + 180.0) % 360.0 - 180.0
        dist = (tilt[:, None] - mid_tilt) ** 2 + (np.cos(np.radians(tilt))[:, None] * d_pan) ** 2
        counts = self.hidden_by.sum(axis=2)
        j, i = np.unravel_index(int(np.argmin(np.where(counts == counts.max(), dist, np.inf))),
                                dist.shape)
        names = tuple(n for n, h in zip(self.target_names, self.hidden_by[j, i], strict=True)
                      if h)
        return float(pan[i]), float(tilt[j]), names

    def coverage_by_count(self) -> dict[str, float] | None:
        """``{"1": .., "2": ..}``: the map's coverage of the cells where obstacles hide at
        least that many targets (the construction's region hides two at once, so an
        agent cannot find one by elimination; the rim around it hides one)."""
        if self.flagged is None:
            return None
        counts = self.hidden_by.sum(axis=2)
        return {str(k): round(self.share(self.flagged, counts >= k), 6)
                for k in range(1, int(counts.max()) + 1)}

    def to_dict(self) -> dict[str, Any]:
        """``known_truth.json``: the shares, the grid, and the hidden cells as rectangles."""
        hidden, worse = self.hidden, self.worse or {}
        cov = ff = core = None
        if self.flagged is not None:
            cov = round(self.share(self.flagged, self.hidden), 6)
            ff = round(self.share(self.flagged, self.clear), 6)
            counts = self.hidden_by.sum(axis=2)
            core = round(self.share(self.flagged, counts == counts.max()), 6)
        theta, phi, names = self.hidden_view()
        return {
            "rule": RULE, "obstacles": list(self.obstacles),
            "grid": {"n_pan": len(self.pan_edges) - 1, "n_tilt": len(self.tilt_edges) - 1,
                     "pan": [float(self.pan_edges[0]), float(self.pan_edges[-1])],
                     "tilt": [float(self.tilt_edges[0]), float(self.tilt_edges[-1])],
                     "radius": self.radius,
                     "source": "worse_region" if self.worse is not None else "zone",
                     "weights": "cell area on the sphere, d_pan (sin tilt_hi - sin tilt_lo)"},
            "hidden_share": round(self.share(hidden), 6),
            "clear_share": round(self.share(self.clear), 6),
            "hidden_share_by_target": {n: round(self.share(self.hidden_by[..., k]), 6)
                                       for k, n in enumerate(self.target_names)},
            "worse_share": None if self.flagged is None else round(self.share(self.flagged), 6),
            "delta": worse.get("delta"), "level": worse.get("level"),
            "coverage_of_hidden": cov, "false_flag_share_of_clear": ff,
            "coverage_by_targets_hidden": self.coverage_by_count(),
            "coverage_of_target_region": core, "target_region": TARGET_REGION,
            "targets": dict(TARGETS),
            "meets_targets": None if core is None or np.isnan(core) else bool(
                core >= TARGETS["coverage_at_least"] and ff <= TARGETS["false_flag_at_most"]),
            "hidden_view": {"theta": theta, "phi": phi, "radius": self.radius,
                            "targets_hidden": list(names)},
            "recommendation": self.recommended,
            "hidden_cells": _rectangles(hidden, self.pan_edges, self.tilt_edges)}


def _centres(edges: np.ndarray) -> np.ndarray:
    return (edges[:-1] + edges[1:]) / 2


def _rectangles(mask: np.ndarray, pan: np.ndarray, tilt: np.ndarray) -> list[list[float]]:
    """True cells merged along pan: ``[pan_lo, pan_hi, tilt_lo, tilt_hi]`` (as the map's)."""
    out = []
    for j, row in enumerate(mask):
        steps = np.diff(np.concatenate([[0], row.astype(int), [0]]))
        for a, b in zip(np.flatnonzero(steps == 1), np.flatnonzero(steps == -1), strict=True):
            out.append([round(float(v), 2) for v in (pan[a], pan[b], tilt[j], tilt[j + 1])])
    return out


def flagged_cells(record: dict[str, Any], pan: np.ndarray, tilt: np.ndarray) -> np.ndarray:
    """The map's flagged cells on the grid ``pan`` x ``tilt`` (edges), from its rectangles."""
    pc, tc = _centres(pan), _centres(tilt)
    out = np.zeros((len(tc), len(pc)), bool)
    for lo, hi, bottom, top in record.get("cells", []):
        out |= np.outer((tc > bottom) & (tc < top), (pc > lo) & (pc < hi))
    return out


@functools.lru_cache(maxsize=4)
def _cast(scene: Any, views: tuple[tuple[float, float, float], ...]
          ) -> tuple[np.ndarray, np.ndarray]:
    """``(seen, seen without obstacles)``, ``(n_views, n_targets)``; kept for a report's
    several uses (the section, the plot, the render)."""
    import dataclasses

    from vpopt.scene.viewpoint import Viewpoint
    from vpopt.scene.visibility import Occlusion

    vps = [Viewpoint(*v) for v in views]
    out = []
    for s in (scene, dataclasses.replace(scene, obstacles=())):
        with Occlusion(s) as occlusion:
            seen = occlusion.visible_many(vps)
        seen.setflags(write=False)
        out.append(seen)
    return out[0], out[1]


def hides_anything(scene: Any) -> bool:
    """Whether the scene has an obstacle the visibility rays can hit (else no ray cast)."""
    return any(o.collides for o in scene.obstacles)


def known_truth(scene: Any, pan_edges: Any, tilt_edges: Any, radius: float,
                worse: dict[str, Any] | None = None,
                recommended: tuple[float, float, float] | None = None) -> KnownTruth | None:
    """The hidden and clear cells of the grid (edges, degrees) at ``radius``; None where
    no obstacle hides a target on it. ``worse``: a ``worse_region`` record on that grid;
    ``recommended``: a ``(theta, phi, radius)`` whose targets are cast too."""
    if not hides_anything(scene):
        return None
    pan, tilt = np.asarray(pan_edges, float), np.asarray(tilt_edges, float)
    pc, tc = _centres(pan), _centres(tilt)
    views = tuple((float(p), float(t), float(radius)) for t in tc for p in pc)
    extra = () if recommended is None else (tuple(float(v) for v in recommended),)
    seen, bare = _cast(scene, views + extra)
    shape = (len(tc), len(pc), -1)
    hidden_by = (~seen[:len(views)] & bare[:len(views)]).reshape(shape)
    if not hidden_by.any():
        return None
    area = np.outer(np.diff(np.sin(np.radians(tilt))), np.radians(np.diff(pan)))
    names = tuple(scene.target_names)
    rec = None if not extra else {
        **dict(zip(("theta", "phi", "radius"), extra[0], strict=True)),
        "targets_unseen": [n for n, s in zip(names, seen[-1], strict=True) if not s],
        "targets_hidden_by_obstacles": [n for n, s, b in zip(names, seen[-1], bare[-1],
                                                             strict=True) if b and not s]}
    return KnownTruth(pan, tilt, float(radius), area, hidden_by,
                      seen[:len(views)].reshape(shape).all(axis=2), names,
                      tuple(o.name for o in scene.obstacles if o.collides), worse,
                      None if worse is None else flagged_cells(worse, pan, tilt), rec)


def scene_of(data: ReportData) -> Any:
    """The report's scene: its config's ``scene`` (the default scene if none or unreadable)."""
    from vpopt.scene.config import SceneConfig

    values = data.config().get("scene")
    try:
        return SceneConfig.from_dict(values) if values else SceneConfig()
    except (TypeError, ValueError):
        return SceneConfig()


def _grid(data: ReportData, record: dict[str, Any] | None
          ) -> tuple[np.ndarray, np.ndarray, float]:
    """The map's grid edges and radius, or the default grid over the study's zone."""
    from vpopt.decision.worse_region import N_GRID
    from vpopt.report.plane import _zone, recommendation, trial_points

    grid = (record or {}).get("grid") or {}
    rec = (record or {}).get("recommendation") or {}
    if {"n_pan", "n_tilt", "pan", "tilt"} <= set(grid):
        n, lo_hi = (grid["n_pan"], grid["n_tilt"]), (grid["pan"], grid["tilt"])
    else:
        zone = _zone(data, trial_points(data.runs)[0])
        n, lo_hi = N_GRID, (zone.pan, zone.tilt)
    radius = rec.get("radius")
    if radius is None:
        ours = recommendation(data)
        radius = ours[2] if ours else scene_of(data).camera_region.radius[0]
    return (np.linspace(*lo_hi[0], int(n[0]) + 1), np.linspace(*lo_hi[1], int(n[1]) + 1),
            float(radius))


def report_truth(data: ReportData) -> KnownTruth | None:
    """:func:`known_truth` for a study's report (None for a grid or an obstacle-free scene;
    a failed ray cast is logged and leaves the report as it would be without it)."""
    if data.kind != "study" or not hides_anything(scene := scene_of(data)):
        return None
    from vpopt.report.plane import recommendation, worse_region

    record = worse_region(data)
    try:
        return known_truth(scene, *_grid(data, record), worse=record,
                           recommended=recommendation(data))
    except Exception as exc:  # noqa: BLE001 - a renderer-less machine keeps its report
        log.warning("report %s: no known truth (%s: %s)", data.name, type(exc).__name__, exc)
        return None


def _names(names: list[str]) -> str:
    return ", ".join(names[:-1]) + " and " + names[-1] if len(names) > 1 else "".join(names)


def _recommended_text(d: dict[str, Any]) -> str:
    rec = d["recommendation"]
    if rec is None:
        return ""
    where = f"The recommended view (θ={rec['theta']:.1f}° φ={rec['phi']:.1f}°)"
    if not rec["targets_unseen"]:
        return f" {where} sees every target."
    unseen, by = rec["targets_unseen"], rec["targets_hidden_by_obstacles"]
    why = ("" if not by else " (hidden by the obstacles)" if by == unseen else
           f" (the obstacles hide {_names(by)})")
    return f" {where} does not see {_names(unseen)}{why}."


def truth_text(truth: KnownTruth) -> list[str]:
    """The report's paragraphs: where the scene hides what, and how the map compares."""
    d = truth.to_dict()
    which = [n for n, s in d["hidden_share_by_target"].items() if s > 0]
    g, verb = d["grid"], "hides" if len(truth.obstacles) == 1 else "hide"
    first = (f"The scene's {_names(list(truth.obstacles))} {verb} {_names(which)} from "
             f"{d['hidden_share']:.1%} of the searched zone's area (the hidden region: views "
             "where an obstacle hides at least one target that the scene without obstacles "
             f"shows); {d['clear_share']:.1%} of it sees every target. Ray cast from the "
             f"centre of each of {g['n_pan']} x {g['n_tilt']} cells at radius "
             f"{g['radius']:g} m (dashed on the plane plot)."
             + _recommended_text(d))
    if d["coverage_of_hidden"] is None:
        return [first, "best.json has no worse-region map (the result above says why), so "
                       "its coverage of the hidden region cannot be measured."]
    met = "met" if d["meets_targets"] else "not met"
    core = d["coverage_of_target_region"]
    core_text = "" if core is None or np.isnan(core) else f"{core:.1%}"
    return [first, (f"The worse-region map (worse than the recommendation by more than "
                    f"{d['delta']:.3g} with posterior probability >= {d['level']:g}) covers "
                    f"{core_text or 'none'} of the region's core (where the obstacles "
                    f"hide the most targets at once: {_names(core_names(truth))}) and "
                    f"{d['coverage_of_hidden']:.1%} of the whole hidden region; it flags "
                    f"{d['false_flag_share_of_clear']:.1%} of the views that see every "
                    f"target (targets: at least {TARGETS['coverage_at_least']:.0%} of the "
                    f"core, at most {TARGETS['false_flag_at_most']:.0%} of the clear "
                    f"views; {met}). By targets hidden: "
                    + ", ".join(f"{k} or more {v:.1%}" for k, v in
                                (d["coverage_by_targets_hidden"] or {}).items()) + ".")]


def core_names(truth: KnownTruth) -> list[str]:
    """The targets hidden somewhere in the core (the cells hiding the most at once)."""
    counts = truth.hidden_by.sum(axis=2)
    hid = truth.hidden_by[counts == counts.max()].any(axis=0)
    return [n for n, h in zip(truth.target_names, hid, strict=True) if h]


def write_truth(directory: Path, truth: KnownTruth) -> Path:
    """``known_truth.json`` in the report directory (atomically)."""
    from vpopt.atomic import write_text_atomic

    text = json.dumps(truth.to_dict(), indent=2) + "\n"
    return write_text_atomic(Path(directory) / "known_truth.json", text)


def outline(truth: KnownTruth) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The hidden region's boundary: every cell edge between a hidden cell and one that is
    not (or the zone's edge; pan wraps on a periodic zone), in trial coordinates."""
    h, pan, tilt = truth.hidden, truth.pan_edges, truth.tilt_edges
    n_t, n_p = h.shape
    segments = []
    for j, i in np.argwhere(h):
        left = h[j, i - 1] if i > 0 or truth.periodic else False
        right = h[j, (i + 1) % n_p] if i < n_p - 1 or truth.periodic else False
        for side, there in ((pan[i], left), (pan[i + 1], right)):
            if not there:
                segments.append(((side, tilt[j]), (side, tilt[j + 1])))
        for level, there in ((tilt[j], j > 0 and h[j - 1, i]),
                             (tilt[j + 1], j < n_t - 1 and h[j + 1, i])):
            if not there:
                segments.append(((pan[i], level), (pan[i + 1], level)))
    return [((float(a), float(b)), (float(c), float(d))) for (a, b), (c, d) in segments]


def draw_outline(ax: Any, truth: Any, legend: bool, color: str) -> None:
    """Dash the outline of the region the scene's obstacles hide (``truth``: a
    :class:`~vpopt.report.known_truth.KnownTruth`), copied a turn left and right so that
    a region crossing pan 0 shows at both ends."""
    from matplotlib.collections import LineCollection

    segments = []
    for (p0, t0), (p1, t1) in outline(truth):
        shift = p0 % 360.0 - p0
        segments += [((p0 + s, t0), (p1 + s, t1)) for s in (shift - 360, shift, shift + 360)]
    ax.add_collection(LineCollection(segments, colors=color, linestyles="--", linewidths=1.3,
                                     zorder=3, label="hidden by the scene (ray cast)"
                                     if legend else None))
