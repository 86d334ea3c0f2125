"""The run record and the one writer of ``runs.csv`` / ``curves.csv``, for studies and grids.

A run's *record* is the JSON-clean dict :func:`vpopt.experiment.runner.run_one` returns
(``RunResult.to_dict()`` plus ``wall_s`` and ``pid``). A study stores its records in the
Optuna storage, a grid gets them from its runs; both turn them into rows here:

- ``runs.csv``: one row per run (``RUN_COLUMNS``), ``stage`` = ``search``, ``confirm`` or
  ``grid``; ``status`` is the run's ``RunResult.status``: ``ok``, or ``collapsed`` (its VAE
  collapsed and it scores as image-blind; kept, never dropped). Records stored before
  the status existed read as ``ok`` (:func:`run_status`); ``compute`` is the device and
  precision the run was computed with (``cpu/bf16``: a CPU with bf16 units; a study
  resumed on another machine may mix them, ``vpopt.objective.cache``); ``wall_s`` is
  what this call took (a fraction of a second when the run came from the cache) and
  ``compute_s`` what the run cost when it was computed (:func:`compute_seconds`), so a
  study's compute is ``runs.csv``'s ``compute_s`` summed, whatever was reused;
- ``curves.csv``: one row per logged reward (``CURVE_COLUMNS``), long format.

:func:`write_run_tables` writes both atomically (``vpopt.atomic``), so a reader never sees
a half-written file. This is what ``vpopt.stats`` and ``vpopt report`` read; this module
imports neither Optuna nor torch.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from vpopt.atomic import write_text_atomic
from vpopt.scene.viewpoint import PAPER_GRID
from vpopt.stats.frames import viewpoint_key

RUN_COLUMNS = [
    "study", "stage", "trial", "candidate", "theta", "phi", "radius", "seed", "seed_index",
    "score", "normalised_score", "status", "budget", "compute", "objective", "run_dir",
    "cache_key", "cached",
    "wall_s", "compute_s", "worker", "datetime_complete",
]
CURVE_COLUMNS = ["study", "stage", "trial", "theta", "phi", "radius", "seed", "generation",
                 "reward"]
_PAPER_KEYS = {viewpoint_key(t, p): label for label, t, p in PAPER_GRID}


def paper_label(theta: float, phi: float) -> str:
    """The Table I letter (a..f) of a viewpoint, or ``""`` if it is not one of the six."""
    return _PAPER_KEYS.get(viewpoint_key(theta, phi), "")


def run_status(record: dict[str, Any]) -> str:
    """A run record's status; ``"ok"`` for records written before runs had one."""
    status = record.get("status")
    return str(status) if status else "ok"


def with_status(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with a ``status`` column: an old runs.csv's missing status reads ``ok``."""
    out = frame.copy()
    if "status" not in out.columns:
        out["status"] = "ok"
    out["status"] = [s if isinstance(s, str) and s else "ok" for s in out["status"]]
    return out


def compute_label(record: dict[str, Any]) -> str:
    """``"cpu/bf16"``: the device and precision a run was computed with (``""``: unknown)."""
    compute = record.get("compute") or {}
    if not compute.get("device"):
        return ""
    return f"{compute['device']}/{compute.get('precision', '?')}"


def compute_seconds(record: dict[str, Any]) -> float:
    """A run's compute seconds, as its objective timed it (kept when served from a
    cache): ``timings.total`` if given, else the sum of its stages' timings (the world
    model's ``data``, ``vae``, ...; the pixel probe's ``simulate_s``, ...), else the
    wall seconds of the call. The seconds of VAE attempts that collapsed and were
    retrained (``controller.vae_collapses``, the pipeline's recorded retry rule) are
    added: ``timings.vae`` is the attempt that was kept, and a retry is part of the
    run's cost."""
    timings = record.get("timings") or {}
    retries = sum(float(c.get("seconds") or 0.0)
                  for c in (record.get("controller") or {}).get("vae_collapses") or ())
    if "total" in timings:
        return float(timings["total"]) + retries
    stages = [float(v) for v in timings.values() if isinstance(v, int | float)]
    return (float(sum(stages)) if stages else float(record.get("wall_s") or 0.0)) + retries


def run_row(record: dict[str, Any], *, study: str, stage: str, trial: int | None = None,
            candidate: str = "", seed_index: int = -1, worker: str = "", when: str = "",
            objective: str = "") -> dict[str, Any]:
    """One ``runs.csv`` row (``RUN_COLUMNS``) of a run's record.

    ``objective`` is the fallback for records that do not name theirs; ``worker`` is
    ``host:pid`` and ``when`` the ISO time the run completed.
    """
    vp = record["viewpoint"]
    return {
        "study": study, "stage": stage, "trial": trial, "candidate": candidate,
        "theta": vp["theta"], "phi": vp["phi"], "radius": vp["radius"],
        "seed": int(record["seed"]), "seed_index": seed_index, "score": record["score"],
        "normalised_score": record.get("normalised_score"), "status": run_status(record),
        "budget": (record.get("budget") or {}).get("name", ""),
        "compute": compute_label(record),
        "objective": record.get("objective", objective), "run_dir": record.get("run_dir", ""),
        "cache_key": record.get("cache_key", ""), "cached": bool(record.get("cached", False)),
        "wall_s": record.get("wall_s"), "compute_s": compute_seconds(record),
        "worker": worker, "datetime_complete": when,
    }


def curve_part(row: dict[str, Any], record: dict[str, Any]) -> pd.DataFrame:
    """The run's logged rewards as ``curves.csv`` rows, labelled like its ``row``."""
    curve = np.asarray(record.get("curve") or [], dtype=float).reshape(-1, 2)
    part = pd.DataFrame({"generation": curve[:, 0].astype(int), "reward": curve[:, 1]})
    for key in ("study", "stage", "trial", "theta", "phi", "radius", "seed"):
        part[key] = row[key]
    return part[CURVE_COLUMNS]


def run_frames(rows: list[dict[str, Any]], curves: list[pd.DataFrame]
               ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``(runs, curves)`` DataFrames of ``RUN_COLUMNS`` / ``CURVE_COLUMNS`` rows."""
    runs = pd.DataFrame(rows, columns=RUN_COLUMNS)
    runs["trial"] = runs["trial"].astype("Int64")
    parts = [c for c in curves if len(c)]
    curve_df = (pd.concat(parts, ignore_index=True) if parts
                else pd.DataFrame(columns=CURVE_COLUMNS))
    curve_df["trial"] = curve_df["trial"].astype("Int64")
    return runs, curve_df


def write_csv(frame: pd.DataFrame, path: Path) -> Path:
    """Write ``frame`` to ``path`` with :func:`vpopt.atomic.write_text_atomic`."""
    return write_text_atomic(path, frame.to_csv(index=False))


def write_run_tables(runs: pd.DataFrame, curves: pd.DataFrame, report_dir: Path
                     ) -> tuple[Path, Path]:
    """Write ``runs.csv`` and ``curves.csv`` under ``report_dir``; their paths."""
    return (write_csv(runs, report_dir / "runs.csv"),
            write_csv(curves, report_dir / "curves.csv"))
