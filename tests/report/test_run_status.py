"""Runs are never dropped: a collapsed run is a row with its status, counted in the report."""

from __future__ import annotations

import textwrap

import optuna
import pandas as pd
import pytest
from report_helpers import write_grid

from vpopt.cli import main
from vpopt.experiment.grid import run_grid
from vpopt.experiment.grid_config import load_grid
from vpopt.experiment.records import RUN_COLUMNS
from vpopt.report.analysis import analyse
from vpopt.report.data import load_report
from vpopt.study.tables import tables

COLLAPSING = '''
"""Test objective: wrapped_peak whose runs at pan 0, tilt 45 report a collapsed VAE."""
from vpopt.objective.synthetic import wrapped_peak


def collapses(viewpoint, seed, budget, runs_dir, scene=None):
    result = wrapped_peak(viewpoint, seed, budget, runs_dir, scene)
    if viewpoint.theta == 0 and viewpoint.phi == 45:
        result.status = "collapsed"
    return result
'''


@pytest.fixture
def collapsing(tmp_path, monkeypatch):
    folder = tmp_path / "objectives"
    folder.mkdir()
    (folder / "vpopt_test_collapsing.py").write_text(textwrap.dedent(COLLAPSING))
    monkeypatch.syspath_prepend(str(folder))
    yield "vpopt_test_collapsing:collapses"
    import sys

    sys.modules.pop("vpopt_test_collapsing", None)


def test_collapsed_runs_are_rows_and_the_report_counts_them(tmp_path, collapsing):
    path = write_grid(tmp_path / "g.toml", objective=collapsing, seeds=2,
                      grid="thetas = [0, 90]\nphis = [30, 45]")
    assert main(["grid", str(path), "--no-progress", "--no-renders"]) == 0
    d = tmp_path / "reports" / "syn"
    runs = pd.read_csv(d / "runs.csv")
    assert list(runs.columns) == RUN_COLUMNS and len(runs) == 8
    collapsed = runs[runs["status"] == "collapsed"]
    assert len(collapsed) == 2 and set(collapsed["phi"]) == {45.0}
    assert set(collapsed["theta"]) == {0.0} and set(runs["status"]) == {"ok", "collapsed"}
    views = pd.read_csv(d / "viewpoints.csv").set_index("key")
    assert views["collapsed"].sum() == 2 and views["collapse_rate"].max() == 1.0
    assert views.loc["theta=0 phi=45", "collapsed"] == 2
    assert views.loc["theta=0 phi=45", "n"] == 2  # kept in the statistics
    md = (d / "summary.md").read_text()
    assert "| collapsed |" in md and "2 of 2 (100%)" in md
    assert "2 of 8 runs at 1 viewpoint(s) had a collapsed VAE" in md


def test_old_runs_table_without_status_loads_and_resumes(tmp_path, collapsing):
    path = write_grid(tmp_path / "g.toml", objective=collapsing, seeds=2,
                      grid="thetas = [0]\nphis = [30, 45]")
    config = load_grid(path)
    first = run_grid(config, progress=False)
    old = pd.read_csv(first.runs_csv).drop(columns="status")
    old.to_csv(first.runs_csv, index=False)  # a runs.csv written before the column existed
    data = load_report(first.report_dir)
    assert set(data.runs["status"]) == {"ok"}  # a missing status reads as "ok"
    assert analyse(data).viewpoints["collapsed"].sum() == 0
    again = run_grid(config, progress=False)
    assert again.n_computed == 0 and again.n_cached == 4  # resumed, nothing recomputed
    runs = pd.read_csv(again.runs_csv)
    assert list(runs.columns) == RUN_COLUMNS
    pd.testing.assert_frame_equal(runs.drop(columns="status"), old)  # rows kept as they were
    assert sorted(runs["status"]) == ["collapsed", "collapsed", "ok", "ok"]  # from the records


def _record(status: str | None) -> dict:
    rec = {"viewpoint": {"theta": 90.0, "phi": 30.0, "radius": 1.8}, "seed": 7,
           "score": -1.0, "curve": [[0, -2.0], [5, -1.0]], "budget": {"name": "smoke"}}
    if status is not None:
        rec["status"] = status
    return rec


def test_study_tables_carry_the_status_and_read_old_records_as_ok():
    study = optuna.create_study(direction="maximize")
    dist = {"theta": optuna.distributions.FloatDistribution(0, 360)}
    for status in (None, "collapsed", "ok"):
        study.add_trial(optuna.trial.create_trial(
            params={"theta": 90.0}, distributions=dist, value=-1.0,
            user_attrs={"runs": [_record(status)]}))
    runs, curves = tables(study)
    assert list(runs.columns) == RUN_COLUMNS
    assert list(runs["status"]) == ["ok", "collapsed", "ok"]
    assert len(curves) == 6


def test_compute_spent_counts_a_run_listed_twice_once():
    import pandas as pd

    from vpopt.report.provenance import compute_spent

    runs = pd.DataFrame({"stage": ["search", "confirm", "confirm", "screen"],
                         "cache_key": ["a", "a", "b", "s"],
                         "compute_s": [100.0, 100.0, 50.0, 2.0]})
    assert compute_spent(runs) == {"runs": 2, "runs_s": 150.0, "screen": 1,
                                   "screen_s": 2.0, "total_s": 152.0,
                                   "stages": {"search": {"runs": 1, "s": 100.0},
                                              "confirm": {"runs": 1, "s": 50.0}}}
    one_stage = runs[runs["stage"] == "confirm"]
    assert "stages" not in compute_spent(one_stage)  # nothing to split
    assert compute_spent(runs.drop(columns="compute_s")) == {}  # an old runs.csv


def test_compute_time_says_where_the_compute_went():
    import pandas as pd

    from vpopt.report.provenance import Provenance, compute_spent

    runs = pd.DataFrame({"stage": ["search"] * 3 + ["confirm"] * 2 + ["screen"],
                         "cache_key": list("abcdes"),
                         "compute_s": [3600.0, 3600.0, 3600.0, 1800.0, 1800.0, 30.0]})
    text = Provenance(budget="standard", spent=compute_spent(runs)).spent_text()
    assert text.startswith("4.01 h of compute (5 runs 4.00 h (search 3 runs 3.00 h, "
                           "confirm 2 runs 60.0 min), a screen of 1 runs 30 s")


@pytest.mark.parametrize("key, attempts", [("4ebfa7d6cb2b5b7b", 1), ("932ba0567e2aa764", 3)])
def test_compute_s_counts_the_vae_attempts_that_collapsed(key, attempts):
    """Two committed standard runs: one whose first VAE collapsed and was retrained, one
    whose three attempts all collapsed (scored image-blind). Their ``timings`` hold only
    the kept attempt (or only the data stage), so the retries' seconds must be added."""
    import json
    from pathlib import Path

    from vpopt.experiment.records import compute_seconds

    path = Path(__file__).resolve().parents[2] / "reports" / "standard-runs" / key
    record = json.loads((path / "result.json").read_text().split("\n", 1)[1])
    retries = record["controller"]["vae_collapses"]
    assert len(retries) == attempts and all(c["seconds"] > 60 for c in retries)
    assert compute_seconds(record) == pytest.approx(
        sum(record["timings"].values()) + sum(c["seconds"] for c in retries))
