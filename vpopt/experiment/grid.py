"""``run_grid(config) -> GridResult``: what ``vpopt grid`` does before it reports.

Every ``(viewpoint, seed)`` pair of the grid is one job in a single flat list, run by
``n_jobs`` loky processes (``inner_max_num_threads=1``: several single-threaded trainings
beat one trainer fighting over the cores) by the runner a study uses
(:func:`vpopt.experiment.runner.iter_runs`), so a run is evaluated and recorded exactly as
a study trial's seed is. The objective caches every run under ``runs_dir``: re-running a grid
recomputes nothing, and a killed grid resumes (finished runs return at once, a killed run
resumes from its last stage file). The runs go seed by seed across the views
(:func:`seed_major`), so a grid stopped early holds the same seeds at every view.

Tables: ``reports/<name>/runs.csv`` (``RUN_COLUMNS``, ``stage="grid"``) and ``curves.csv``
(``CURVE_COLUMNS``), rows and writer of :mod:`vpopt.experiment.records` as for a study, are
rewritten atomically after every completed run, so a kill loses no completed run from
them. A row already in ``runs.csv`` for the same ``cache_key`` is kept as it is when its
run comes back from the cache, so a re-run leaves the tables byte-for-byte unchanged.
``grid.json`` holds the configuration, the seed list, the machine and the package
versions the runs were made with.
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import socket
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from vpopt.atomic import write_json_atomic
from vpopt.experiment import compute
from vpopt.experiment.grid_config import GridConfig
from vpopt.experiment.records import (
    RUN_COLUMNS,
    curve_part,
    paper_label,
    run_frames,
    run_row,
    write_run_tables,
)
from vpopt.experiment.runner import iter_runs, machine_info
from vpopt.masking import scrub
from vpopt.objective.result import package_versions

log = logging.getLogger("vpopt.grid")
STAGE = "grid"


@dataclass
class GridResult:
    """What :func:`run_grid` achieved; ``records`` are the runs' JSON-clean records."""

    name: str
    report_dir: Path
    runs_csv: Path
    curves_csv: Path
    n_runs: int
    n_computed: int = 0
    n_cached: int = 0
    records: list[dict[str, Any]] = field(default_factory=list)
    failures: list[dict[str, Any]] = field(default_factory=list)
    note: str = ""


def grid_row(config: GridConfig, record: dict[str, Any], seed_index: int) -> dict[str, Any]:
    """One ``runs.csv`` row of a grid run's record (candidate: its Table I letter)."""
    vp = record["viewpoint"]
    return run_row(record, study=config.name, stage=STAGE,
                   candidate=paper_label(vp["theta"], vp["phi"]), seed_index=seed_index,
                   worker=f"{socket.gethostname()}:{record.get('pid', '?')}", when=_now(),
                   objective=config.objective)


def _old_rows(path: Path) -> dict[str, dict[str, Any]]:
    """Rows of an existing ``runs.csv`` by cache key (to keep them unchanged on re-runs).

    A table written before runs had a ``status`` gets it from the run's record (``add``);
    one written before the ``compute`` column gets it blank (unknown, as it was); one
    written before ``compute_s`` gets it from the record too (what the run cost is in it).
    """
    if not path.exists():
        return {}
    try:
        old = pd.read_csv(path, dtype={"trial": "Int64"}, keep_default_na=True)
    except (pd.errors.EmptyDataError, pd.errors.ParserError):
        return {}
    for column in ("status", "compute"):
        if column not in old.columns:
            old[column] = ""
    if "compute_s" not in old.columns:
        old["compute_s"] = np.nan
    if sorted(old.columns) != sorted(RUN_COLUMNS):
        return {}
    old = old[RUN_COLUMNS]
    old = old[old["stage"] == STAGE]
    return {str(r["cache_key"]): r for r in old.to_dict(orient="records") if r["cache_key"]}


class _Tables:
    """The grid's runs/curves tables, rewritten atomically as runs complete."""

    def __init__(self, config: GridConfig) -> None:
        self.config = config
        self.runs_csv = config.report_dir / "runs.csv"
        self.curves_csv = config.report_dir / "curves.csv"
        self.old = _old_rows(self.runs_csv)
        self.rows: dict[int, dict[str, Any]] = {}
        self.curves: dict[int, pd.DataFrame] = {}
        self.seed_index = {int(s): i for i, s in enumerate(config.seed_list())}

    def add(self, index: int, record: dict[str, Any]) -> None:
        row = grid_row(self.config, record, self.seed_index.get(int(record["seed"]), -1))
        kept = self.old.get(row["cache_key"])
        # A run served from the cache keeps the row of the computation that made it
        # (and, from a table older than the status column, gains the record's status).
        if kept is not None and row["cached"]:
            old, spent = kept["status"], kept["compute_s"]
            row = {**kept, "status": old if isinstance(old, str) and old else row["status"],
                   "compute_s": row["compute_s"] if pd.isna(spent) else spent}
        self.rows[index] = row
        self.curves[index] = curve_part(row, record)

    def write(self) -> None:
        order = sorted(self.rows)
        runs, curves = run_frames([self.rows[i] for i in order],
                                  [self.curves[i] for i in order])
        write_run_tables(runs, curves, self.config.report_dir)


def _write_meta(config: GridConfig, records: list[dict[str, Any]], computed: int) -> None:
    """``grid.json``: configuration, seeds, machine and versions (see module docstring)."""
    path = config.report_dir / "grid.json"
    old: dict[str, Any] = {}
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            old = {}
    same = old.get("identity") == json.loads(json.dumps(config.identity()))
    versions = [r["versions"] for r in records if r.get("versions")]
    if not versions and same:  # the start of a re-run: keep what the runs were made with
        versions = old.get("all_versions") or []
    distinct = [json.loads(v) for v in sorted({json.dumps(v, sort_keys=True) for v in versions})]
    # A re-run served from the cache keeps the machine the runs were made on.
    machine = old.get("machine") if (same and computed == 0 and old.get("machine")) \
        else machine_info()
    meta = {"kind": "grid", "name": config.name, "identity": config.identity(),
            "config": config.to_dict(), "grid_file": config.source_text,
            "seeds": config.seed_list(), "budget": config.budget.to_dict(),
            "machine": machine, "versions": distinct[0] if distinct else package_versions(),
            "all_versions": distinct, "n_runs": len(records) or old.get("n_runs", 0),
            "created": old.get("created") if same and old.get("created") else _now(),
            "argv": sys.argv}
    write_json_atomic(path, scrub(meta))  # no password of any URL in the record


def _now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def _identity_note(config: GridConfig) -> str:
    path = config.report_dir / "grid.json"
    if not path.exists():
        return ""
    try:
        old = json.loads(path.read_text()).get("identity")
    except (OSError, json.JSONDecodeError):
        return ""
    want = json.loads(json.dumps(config.identity()))
    if old is None or old == want:
        return ""
    diff = sorted(k for k in set(want) | set(old) if want.get(k) != old.get(k))
    return (f"reports/{config.name} held a grid with other {', '.join(diff)}; its tables now "
            "describe this grid (the old runs stay in the run cache)")


def seed_major(n_jobs: int, n_seeds: int) -> list[int]:
    """The order a grid computes its viewpoint-major jobs: every view's first seed, then
    every view's second, ...; so a grid stopped early (a session's end) leaves every view
    with the same seeds, a paired design already, where viewpoint-major order would leave
    whole views unrun. The tables keep the jobs' own order."""
    return sorted(range(n_jobs), key=lambda i: (i % n_seeds, i // n_seeds))


def run_grid(config: GridConfig, *, progress: bool = True) -> GridResult:
    """Run (or resume) every ``(viewpoint, seed)`` of ``config``; see the module docstring.

    The runs compute where ``[compute]`` says (:mod:`vpopt.experiment.compute`); this
    process writes every table and ``grid.json`` from the records they return."""
    config.run_spec().resolve()  # a bad objective fails before any work
    with compute.session(config.compute):
        return _run_grid(config, progress)


def _run_grid(config: GridConfig, progress: bool) -> GridResult:
    config.report_dir.mkdir(parents=True, exist_ok=True)
    jobs = config.jobs()
    tables = _Tables(config)
    result = GridResult(config.name, config.report_dir, tables.runs_csv, tables.curves_csv,
                        len(jobs), note=_identity_note(config))
    records: dict[int, dict[str, Any]] = {}
    # Written first too, so a grid killed before its end still states budget and seeds.
    _write_meta(config, [], 0)
    bar = tqdm(total=len(jobs), desc=f"grid {config.name}", unit="run", file=sys.stderr,
               disable=not progress, dynamic_ncols=True)
    try:
        order = seed_major(len(jobs), len(config.seed_list()))
        runs = iter_runs(config.run_spec(), [jobs[i] for i in order], config.n_jobs)
        for position, record, error in runs:
            index = order[position]
            bar.update(1)
            if record is None:
                vp, seed = jobs[index]
                result.failures.append({"viewpoint": vp.to_dict(), "seed": seed,
                                        "error": error})
                log.error("grid %s: %s seed %d failed: %s", config.name, vp.label(), seed,
                          error)
                continue
            records[index] = record
            result.n_cached += bool(record.get("cached"))
            result.n_computed += not record.get("cached")
            tables.add(index, record)
            tables.write()
            bar.set_postfix(cached=result.n_cached, failed=len(result.failures),
                            refresh=False)
    finally:
        bar.close()
        if tables.rows:
            tables.write()
        result.records = [records[i] for i in sorted(records)]
        _write_meta(config, result.records, result.n_computed)
    return result
