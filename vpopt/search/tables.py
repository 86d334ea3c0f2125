"""The tidy results tables of a study, regenerated from its storage.

The Optuna storage is the source of truth: every COMPLETE trial holds its per-seed run
records in ``user_attrs["runs"]``, and the confirm stage's runs are study user attributes
``vpopt_confirm:<theta>:<phi>:<radius>:<seed>`` (a multi-fidelity study's map checks,
:mod:`vpopt.search.map_checks`, ``vpopt_check:...`` the same way, ``stage = "check"``,
after the confirm rows). :func:`write_tables` rebuilds
``runs.csv`` and ``curves.csv`` (the layout and the writer of
:mod:`vpopt.experiment.records`, shared with grids; ``stage`` = ``search`` or
``confirm``) from scratch, so the tables can hold neither lost nor duplicated rows (a
killed trial never became COMPLETE, so its partial runs are not in the storage).

A multi-fidelity study's screen runs (:mod:`vpopt.search.screen`) are study user
attributes ``vpopt_screen:<point>:<seed>``; they are rows of ``runs.csv`` with ``stage =
"screen"`` after every search and confirm row (no curve rows: a screen run stores none),
and are not runs of the decision rung, so :func:`iter_runs` yields them only when asked.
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
CHECK_PREFIX = "vpopt_check:"
SCREEN_PREFIX = "vpopt_screen:"
SEEDS_ATTR = "vpopt_seeds"


def screen_key(point: int, seed: int) -> str:
    """The study user-attribute key of the screen's run at point ``point``, ``seed``."""
    return f"{SCREEN_PREFIX}{int(point)}:{int(seed)}"


def confirm_key(vp: Viewpoint, seed: int) -> str:
    """The study user-attribute key of a confirm run.

    A storage name, not a viewpoint identity (code compares ``Viewpoint`` objects, tables
    use ``vpopt.stats.viewpoint_key``); its format is what stored studies hold.
    """
    return f"{CONFIRM_PREFIX}{vp.theta:.6f}:{vp.phi:.6f}:{vp.radius:.6f}:{int(seed)}"


def iter_runs(study: optuna.Study, *, screen: bool = False) -> Iterator[dict[str, Any]]:
    """Every stored run as ``{stage, trial, candidate, worker, datetime, record}``.

    ``screen``: also the screen rung's runs (``stage = "screen"``), last, by point and
    seed; off by default, so code that looks for decision-rung runs never sees them.
    """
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
    for key in sorted(k for k in attrs if k.startswith(CHECK_PREFIX)):
        item = attrs[key]
        yield {"stage": "check", "trial": None, "candidate": f"check-{item['check'] + 1}",
               "worker": item.get("worker") or {}, "datetime": item.get("datetime", ""),
               "record": item["record"]}
    if not screen:
        return
    keys = [k for k in attrs if k.startswith(SCREEN_PREFIX)]
    for key in sorted(keys, key=lambda k: tuple(int(p) for p in k.split(":")[1:])):
        item = attrs[key]
        yield {"stage": "screen", "trial": None, "candidate": "",
               "worker": item.get("worker") or {}, "datetime": item.get("datetime", ""),
               "record": item["record"]}


def tables(study: optuna.Study) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``(runs, curves)`` DataFrames of everything the storage holds for ``study``."""
    seeds = study.user_attrs.get(SEEDS_ATTR, [])
    seed_index = {int(s): i for i, s in enumerate(seeds)}
    rows, curves = [], []
    for item in iter_runs(study, screen=True):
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
