"""``vpopt grid`` on synthetic objectives: tables, caching, resuming, failures, parallelism."""

from __future__ import annotations

import json
import textwrap

import pandas as pd
import pytest
from report_helpers import digest, write_grid

from vpopt.cli import main
from vpopt.experiment.grid import run_grid
from vpopt.experiment.grid_config import load_grid
from vpopt.experiment.records import CURVE_COLUMNS, RUN_COLUMNS

FLAKY = '''
"""Test objective: wrapped_peak that fails at tilt 45, or interrupts after N calls."""
from vpopt.objective.synthetic import wrapped_peak

calls = 0
INTERRUPT_AFTER = None


def fails_at_45(viewpoint, seed, budget, runs_dir, scene=None):
    if viewpoint.phi == 45:
        raise RuntimeError("no image at tilt 45")
    return wrapped_peak(viewpoint, seed, budget, runs_dir, scene)


def interrupts(viewpoint, seed, budget, runs_dir, scene=None):
    global calls
    calls += 1
    if INTERRUPT_AFTER is not None and calls > INTERRUPT_AFTER:
        raise KeyboardInterrupt
    return wrapped_peak(viewpoint, seed, budget, runs_dir, scene)
'''


@pytest.fixture
def flaky(tmp_path, monkeypatch):
    folder = tmp_path / "objectives"
    folder.mkdir()
    (folder / "vpopt_test_flaky.py").write_text(textwrap.dedent(FLAKY))
    monkeypatch.syspath_prepend(str(folder))
    import vpopt_test_flaky

    yield vpopt_test_flaky
    import sys

    sys.modules.pop("vpopt_test_flaky", None)


def calls(root) -> int:
    log = root / "runs" / "synthetic" / "calls.log"
    return len(log.read_text().splitlines()) if log.exists() else 0


def test_grid_tables_have_the_study_layout(synthetic_grid):
    d = synthetic_grid["report_dir"]
    runs, curves = pd.read_csv(d / "runs.csv"), pd.read_csv(d / "curves.csv")
    assert list(runs.columns) == RUN_COLUMNS and list(curves.columns) == CURVE_COLUMNS
    assert len(runs) == 24 and set(runs["stage"]) == {"grid"} and set(runs["study"]) == {"syn"}
    assert runs["trial"].isna().all()
    assert sorted(runs["seed_index"].unique()) == [0, 1, 2, 3]
    assert runs.groupby(["theta", "phi"]).size().eq(4).all()
    assert sorted(set(runs["candidate"])) == list("abcdef")
    config = load_grid(synthetic_grid["file"])
    assert sorted(set(runs["seed"])) == sorted(config.seed_list())
    assert len(curves) == 24 * config.budget.n_logged
    meta = json.loads((d / "grid.json").read_text())
    assert meta["seeds"] == config.seed_list() and meta["budget"]["name"] == "smoke"
    assert meta["machine"]["cpu_count"] and meta["versions"]["numpy"]


def test_rerun_recomputes_nothing(tmp_path):
    config = load_grid(write_grid(tmp_path / "g.toml", seeds=2))
    first = run_grid(config, progress=False)
    before = (digest(first.runs_csv), digest(first.curves_csv), calls(tmp_path))
    again = run_grid(config, progress=False)
    assert first.n_computed == 12 and again.n_computed == 0 and again.n_cached == 12
    assert all(r["cached"] for r in again.records)
    assert (digest(again.runs_csv), digest(again.curves_csv), calls(tmp_path)) == before


def test_more_seeds_reuse_the_finished_ones(tmp_path):
    path = write_grid(tmp_path / "g.toml", seeds=2)
    run_grid(load_grid(path), progress=False)
    old = pd.read_csv(tmp_path / "reports" / "syn" / "runs.csv")
    more = run_grid(load_grid(path, {"seeds": 4}), progress=False)
    assert (more.n_cached, more.n_computed, calls(tmp_path)) == (12, 12, 24)
    new = pd.read_csv(more.runs_csv)
    kept = new[new["seed_index"] < 2].reset_index(drop=True)
    pd.testing.assert_frame_equal(kept, old)


def test_interrupted_grid_keeps_completed_runs_and_resumes(tmp_path, flaky, capsys):
    path = write_grid(tmp_path / "g.toml", objective="vpopt_test_flaky:interrupts", seeds=2)
    flaky.INTERRUPT_AFTER = 5
    assert main(["grid", str(path), "--no-progress"]) == 130
    assert "interrupted" in capsys.readouterr().err
    runs = pd.read_csv(tmp_path / "reports" / "syn" / "runs.csv")
    assert len(runs) == 5 and not runs["cached"].any()
    # seed by seed across the views: what completed is the first seed of 5 of the 6 views
    assert runs["seed_index"].eq(0).all() and len(runs.groupby(["theta", "phi"])) == 5
    flaky.INTERRUPT_AFTER = None
    result = run_grid(load_grid(path), progress=False)
    assert (result.n_cached, result.n_computed) == (5, 7) and calls(tmp_path) == 12
    full = pd.read_csv(result.runs_csv)  # the tables keep the viewpoint-major order
    assert len(full) == 12 and full["seed_index"].tolist() == [0, 1] * 6


def test_failed_runs_are_reported_and_the_rest_kept(tmp_path, flaky, capsys):
    path = write_grid(tmp_path / "g.toml", objective="vpopt_test_flaky:fails_at_45", seeds=2)
    assert main(["grid", str(path), "--no-progress", "--no-renders"]) == 1
    err = capsys.readouterr().err
    assert err.count("no image at tilt 45") == 6 and "6 run(s) failed" in err
    d = tmp_path / "reports" / "syn"
    assert len(pd.read_csv(d / "runs.csv")) == 6
    assert (d / "summary.md").exists()  # the report covers what completed


def test_grid_runs_viewpoints_and_seeds_in_parallel(tmp_path):
    path = write_grid(tmp_path / "g.toml", objective="report_helpers:waits_for_two_workers",
                      seeds=2, grid="thetas = [0, 90]\nphis = [30, 45]")
    result = run_grid(load_grid(path, {"n_jobs": 2}), progress=False)
    runs = pd.read_csv(result.runs_csv)
    assert len(runs) == 8 and result.n_computed == 8
    assert runs["worker"].nunique() == 2  # two loky processes shared the flat job list
    assert list(runs["seed_index"]) == [0, 1] * 4  # job order, whatever finished first
    # loky measures a worker's memory baseline after its first task: workers reused by
    # the real-objective grid later would take torch's import for a leak and restart.
    from joblib.externals.loky import get_reusable_executor

    get_reusable_executor().shutdown(wait=True)
