"""The tidy results tables of a study, regenerated from its storage.

The Optuna storage is the source of truth: every COMPLETE trial holds its per-seed run
records in ``user_attrs["runs"]``, and the confirm stage's runs are study user attributes
``vpopt_confirm:<theta>:<phi>:<radius>:<seed>``. :func:`write_tables` rebuilds

- ``runs.csv``: one row per run (``RUN_COLUMNS``), ``stage`` = ``search`` or ``confirm``;
  ``status`` is the run's ``RunResult.status``: ``ok``, or ``collapsed`` (its VAE
  collapsed and it scores as image-blind; kept, never dropped). Records stored before
  the status existed read as ``ok`` (:func:`run_status`);
- ``curves.csv``: one row per logged reward (``CURVE_COLUMNS``), long format;

from scratch and swaps each in atomically (``vpopt.atomic``), so a reader never sees a half-written
file and the tables can hold neither lost nor duplicated rows (a killed trial never
became COMPLETE, so its partial runs are not in the storage). This is what
``vpopt.stats`` and ``vpopt report`` read.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from vpopt.atomic import write_text_atomic

if TYPE_CHECKING:  # Optuna is imported where a study is read, not by the table readers
    import optuna

RUN_COLUMNS = [
    "study", "stage", "trial", "candidate", "theta", "phi", "radius", "seed", "seed_index",
    "score", "normalised_score", "status", "budget", "objective", "run_dir", "cache_key", "cached",
    "wall_s", "worker", "datetime_complete",
]
CURVE_COLUMNS = ["study", "stage", "trial", "theta", "phi", "radius", "seed", "generation",
                 "reward"]
CONFIRM_PREFIX = "vpopt_confirm:"
SEEDS_ATTR = "vpopt_seeds"


def confirm_key(viewpoint: dict[str, float], seed: int) -> str:
    """The study user-attribute key of a confirm run (normalised coordinates)."""
    return (f"{CONFIRM_PREFIX}{viewpoint['theta']:.6f}:{viewpoint['phi']:.6f}:"
            f"{viewpoint['radius']:.6f}:{int(seed)}")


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


def iter_runs(study: optuna.Study) -> Iterator[dict[str, Any]]:
    """Every stored run as ``{stage, trial, candidate, worker, datetime, record}``."""
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    for t in sorted(trials, key=lambda t: t.number):
        worker = t.user_attrs.get("worker") or {}
        when = t.datetime_complete.isoformat() if t.datetime_complete else ""
        for record in t.user_attrs.get("runs", []):
            yield {"stage": "search", "trial": t.number, "candidate": "",
                   "worker": worker, "datetime": when, "record": record}
    attrs = study.user_attrs
    for key in sorted(k for k in attrs if k.startswith(CONFIRM_PREFIX)):
        item = attrs[key]
        yield {"stage": "confirm", "trial": None, "candidate": item.get("candidate", ""),
               "worker": item.get("worker") or {}, "datetime": item.get("datetime", ""),
               "record": item["record"]}


def _row(study_name: str, item: dict[str, Any], seed_index: dict[int, int]) -> dict[str, Any]:
    rec, vp, w = item["record"], item["record"]["viewpoint"], item["worker"]
    return {
        "study": study_name, "stage": item["stage"], "trial": item["trial"],
        "candidate": item["candidate"], "theta": vp["theta"], "phi": vp["phi"],
        "radius": vp["radius"], "seed": rec["seed"],
        "seed_index": seed_index.get(int(rec["seed"]), -1), "score": rec["score"],
        "normalised_score": rec.get("normalised_score"), "status": run_status(rec),
        "budget": (rec.get("budget") or {}).get("name", ""),
        "objective": rec.get("objective", ""), "run_dir": rec.get("run_dir", ""),
        "cache_key": rec.get("cache_key", ""), "cached": bool(rec.get("cached", False)),
        "wall_s": rec.get("wall_s"),
        "worker": f"{w.get('host', '?')}:{w.get('pid', '?')}" if w else "",
        "datetime_complete": item["datetime"],
    }


def tables(study: optuna.Study) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``(runs, curves)`` DataFrames of everything the storage holds for ``study``."""
    seeds = study.user_attrs.get(SEEDS_ATTR, [])
    seed_index = {int(s): i for i, s in enumerate(seeds)}
    rows, curves = [], []
    for item in iter_runs(study):
        row = _row(study.study_name, item, seed_index)
        rows.append(row)
        curve = np.asarray(item["record"].get("curve") or [], dtype=float).reshape(-1, 2)
        if len(curve):
            part = pd.DataFrame({"generation": curve[:, 0].astype(int), "reward": curve[:, 1]})
            for key in ("study", "stage", "trial", "theta", "phi", "radius", "seed"):
                part[key] = row[key]
            curves.append(part[CURVE_COLUMNS])
    runs = pd.DataFrame(rows, columns=RUN_COLUMNS)
    runs["trial"] = runs["trial"].astype("Int64")
    curve_df = pd.concat(curves, ignore_index=True) if curves else pd.DataFrame(
        columns=CURVE_COLUMNS)
    curve_df["trial"] = curve_df["trial"].astype("Int64")
    return runs, curve_df


def atomic_write_csv(frame: pd.DataFrame, path: Path) -> None:
    """Write ``frame`` to ``path`` with :func:`vpopt.atomic.write_text_atomic`."""
    write_text_atomic(path, frame.to_csv(index=False))


def write_tables(study: optuna.Study, report_dir: Path) -> tuple[Path, Path]:
    """Regenerate ``runs.csv`` and ``curves.csv`` under ``report_dir``; their paths."""
    runs, curves = tables(study)
    runs_path, curves_path = report_dir / "runs.csv", report_dir / "curves.csv"
    atomic_write_csv(runs, runs_path)
    atomic_write_csv(curves, curves_path)
    return runs_path, curves_path
