"""The tidy results tables of a study, regenerated from its storage.

The Optuna storage is the source of truth: every COMPLETE trial holds its per-seed run
records in ``user_attrs["runs"]`` (:func:`vpopt.search.storage.trial_runs`), and the
deciding stage's runs are study user attributes (:func:`vpopt.decision.confirm.stored_runs`:
the confirm stage's ``vpopt_confirm:<theta>:<phi>:<radius>:<seed>``, and a multi-fidelity
study's map checks, ``vpopt_check:...`` the same way, ``stage = "check"``, after the
confirm rows). :func:`write_tables` rebuilds
``runs.csv`` and ``curves.csv`` (the layout and the writer of
:mod:`vpopt.experiment.records`, shared with grids; ``stage`` = ``search`` or
``confirm``) from scratch, so the tables can hold neither lost nor duplicated rows (a
killed trial never became COMPLETE, so its partial runs are not in the storage).

A multi-fidelity study's screen runs (:mod:`vpopt.study.screen`) are study user
attributes ``vpopt_screen:<point>:<seed>``; they are rows of ``runs.csv`` with ``stage =
"screen"`` after every search and confirm row (no curve rows: a screen run stores none),
and are not runs of the decision rung, so :func:`iter_runs` yields them only when asked.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from vpopt.decision.confirm import stored_runs
from vpopt.experiment.records import curve_part, run_frames, run_row, write_run_tables
from vpopt.search.storage import attr_runs, worker_label

if TYPE_CHECKING:  # Optuna is imported where a study is read
    import optuna

SCREEN_PREFIX = "vpopt_screen:"
SEEDS_ATTR = "vpopt_seeds"
#: the COMPLETE trials the latest ``vpopt study`` aims for (``--n-trials`` may raise the
#: file's ``n_trials``): what ``vpopt status`` counts against
TARGET_ATTR = "vpopt_n_trials"


def screen_key(point: int, seed: int) -> str:
    """The study user-attribute key of the screen's run at point ``point``, ``seed``."""
    return f"{SCREEN_PREFIX}{int(point)}:{int(seed)}"


def iter_runs(study: optuna.Study, *, screen: bool = False) -> Iterator[dict[str, Any]]:
    """Every stored run as ``{stage, trial, candidate, worker, datetime, record}``.

    ``screen``: also the screen rung's runs (``stage = "screen"``), last, by point and
    seed; off by default, so code that looks for decision-rung runs never sees them.
    """
    yield from stored_runs(study)
    if not screen:
        return
    keys = [k for k in study.user_attrs if k.startswith(SCREEN_PREFIX)]
    yield from attr_runs(study, "screen", sorted(
        keys, key=lambda k: tuple(int(p) for p in k.split(":")[1:])))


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
