"""A grid report's check of its scene's written known truth (``[known_truth]``).

A grid on a known-truth scene (``scenes/perception-*.toml``) compares the view the truth
says is better with the one it says is worse. This section states the truth as the scene
file wrote it before the runs, then what the grid's runs say: the paired difference
``better - worse`` over the seeds both views ran (``seed_index`` pairs them), its 95%
Student's t interval, the same in the scene's normalised units against 2 delta (delta =
0.1 of the blind-to-oracle range, the select rule's default), and a verdict in plain words:

- **confirmed**: the interval excludes 0 on the truth's side;
- **contradicted**: it excludes 0 on the other side;
- **not shown**: it holds 0; then the smallest difference the seeds would detect with
  80% power (``vpopt.stats.power.min_detectable_difference``) is given beside it.

The scene file is found from the grid file the report's ``grid.json`` holds
(``[scene] file``, as written, else the shipped scene of that name); a grid whose scene
writes no truth, or is not found, or lacks two seeds at both views, gets no section.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats as sps

from vpopt.report.data import ReportData

DELTA_NORMALISED = 0.1


@dataclass(frozen=True)
class TruthCheck:
    """The truth (``vpopt.scene.truth.WrittenTruth``) and what the runs say of it."""

    truth: Any
    scene_file: str
    n: int
    diff: float
    low: float
    high: float
    span: float | None
    detectable: float | None

    @property
    def verdict(self) -> str:
        if self.low > 0:
            return "confirmed"
        if self.high < 0:
            return "contradicted"
        return "not shown"


def _scene_file(data: ReportData) -> str | None:
    text = (data.grid_meta or {}).get("grid_file")
    if not text:
        return None
    scene = tomllib.loads(text).get("scene")
    if isinstance(scene, str):
        return scene
    return scene.get("file") or scene.get("scene") if isinstance(scene, dict) else None


def _scores(runs: pd.DataFrame, view: tuple[float, float]) -> pd.Series:
    at = runs[np.isclose(runs["theta"], view[0]) & np.isclose(runs["phi"], view[1])]
    return at.set_index("seed_index")["score"]


def check_truth(data: ReportData) -> TruthCheck | None:
    """The section's numbers (module doc), or ``None`` where it does not apply."""
    from vpopt.scene.files import load_truth

    path = _scene_file(data) if data.kind == "grid" else None
    truth = None
    for where in ([path, Path(path).stem] if path else []):  # as written, else shipped
        try:
            truth = load_truth(where)
            break
        except ValueError:
            continue
    if truth is None or data.runs.empty:
        return None
    better, worse = _scores(data.runs, truth.better), _scores(data.runs, truth.worse)
    d = (better - worse).dropna()
    if len(d) < 2:
        return None
    sd = float(d.std(ddof=1))
    half = float(sps.t.ppf(0.975, len(d) - 1)) * sd / math.sqrt(len(d))
    detect = None
    if sd > 0 and abs(d.mean()) <= half:
        from vpopt.stats.power import min_detectable_difference

        detect = float(min_detectable_difference(len(d), sd, paired=True) * sd)
    span = _span(data.runs) if "normalised_score" in data.runs else None
    return TruthCheck(truth, path, len(d), float(d.mean()), float(d.mean() - half),
                      float(d.mean() + half), span, detect)


def _span(runs: pd.DataFrame) -> float | None:
    """The blind-to-oracle range from two runs' scores and normalised scores (they share
    the scene's references): ``(s1 - s2) / (n1 - n2)``."""
    ok = runs.dropna(subset=["normalised_score"])
    if len(ok) < 2:
        return None
    s, n = ok["score"].to_numpy(float), ok["normalised_score"].to_numpy(float)
    i, j = int(np.argmax(n)), int(np.argmin(n))
    return None if n[i] == n[j] else float((s[i] - s[j]) / (n[i] - n[j]))


def truth_text(check: TruthCheck) -> list[str]:
    t = check.truth
    said = (f"The scene file ({check.scene_file}) wrote on {t.written}, before its runs: "
            f"pan {t.better[0]:g}, tilt {t.better[1]:g} scores higher than pan "
            f"{t.worse[0]:g}, tilt {t.worse[1]:g}, which cannot convey the target's "
            f"{t.cue}; the geometry allows a difference of up to {t.effect:g} reward.")
    found = (f"Measured over {check.n} paired seeds: better minus worse {check.diff:+.3f} "
             f"[{check.low:+.3f}, {check.high:+.3f}] (95%, Student's t on the paired "
             f"differences): **{check.verdict}**.")
    out = [said, found]
    if check.span:
        delta = DELTA_NORMALISED * check.span
        out.append(f"In the scene's normalised units {check.diff / check.span:+.2f} "
                   f"[{check.low / check.span:+.2f}, {check.high / check.span:+.2f}], "
                   f"against 2 delta = {2 * DELTA_NORMALISED:.2f} (delta = {delta:.3f} "
                   "reward: 0.1 of the blind-to-oracle range).")
    if check.detectable is not None:
        out.append(f"The data cannot tell: these seeds would detect a difference of "
                   f"{check.detectable:.3g} reward with 80% power.")
    return out
