"""The tidy results tables of a study, regenerated from its storage.

The Optuna storage is the source of truth: every COMPLETE trial holds its per-seed run
records in ``user_attrs["runs"]``, and the confirm stage's runs are study user attributes
``vpopt_confirm:<theta>:<phi>:<radius>:<seed>``. :func:`write_tables` rebuilds
``runs.csv`` and ``curves.csv`` (the layout and the writer of
:mod:`vpopt.experiment.records`, shared with grids; ``stage`` = ``search`` or
``confirm``) from scratch, so the tables can hold neither lost nor duplicated rows (a
killed trial never became COMPLETE, so its partial runs are not in the storage).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from vpopt.experiment.records import curve_part, run_frames, run_row, write_run_tables
from vpopt.scene.viewpoint import Viewpoint
from vpopt.search.storage import worker_label

if TYPE_CHECKING:  # Optuna is imported where a study is read
    import optuna

CONFIRM_PREFIX = "vpopt_confirm:"
SEEDS_ATTR = "vpopt_seeds"


def confirm_key(vp: Viewpoint, seed: int) -> str:
    """The study user-attribute key of a confirm run.

    A storage name, not a viewpoint identity (code compares ``Viewpoint`` objects, tables
    use ``vpopt.stats.viewpoint_key``); its format is what stored studies hold.
    """
    return f"{CONFIRM_PREFIX}{vp.theta:.6f}:{vp.phi:.6f}:{vp.radius:.6f}:{int(seed)}"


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


def tables(study: optuna.Study) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``(runs, curves)`` DataFrames of everything the storage holds for ``study``."""
    seeds = study.user_attrs.get(SEEDS_ATTR, [])
    seed_index = {int(s): i for i, s in enumerate(seeds)}
    rows, curves = [], []
    for item in iter_runs(study):
        rec, w = item["record"], item["worker"]
        row = run_row(rec, study=study.study_name, stage=item["stage"], trial=item["trial"],
                      candidate=item["candidate"],
                      seed_index=seed_index.get(int(rec["seed"]), -1),
                      worker=worker_label(w) if w else "",
                      when=item["datetime"])
        rows.append(row)
        curves.append(curve_part(row, rec))
    return run_frames(rows, curves)


def write_tables(study: optuna.Study, report_dir: Path) -> tuple[Path, Path]:
    """Regenerate ``runs.csv`` and ``curves.csv`` under ``report_dir``; their paths."""
    return write_run_tables(*tables(study), report_dir)
