"""Several trials at once in one process (n_jobs // seeds_per_trial), on SQLite."""

from __future__ import annotations

import signal
import time

import optuna
import pandas as pd
import pytest
from search_helpers import alive, calls, popen_cli, snapshot, sqlite_url, write_study

from vpopt.study import concurrent
from vpopt.study.config import load_study
from vpopt.study.run import run_study
from vpopt.study.trials import StudyError

#: n_jobs = 2 and one seed a trial: two trials at once
TWO_AT_ONCE = dict(n_trials=8, n_jobs=2, seeds_per_trial=1, warm_start=False,
                   sampler__n_startup_trials=3, confirm__n_candidates=0)


def _run(path, **overrides):
    return run_study(load_study(path, overrides), progress=False)


def _trials(tmp_path):
    storage = optuna.storages.RDBStorage(sqlite_url(tmp_path))
    try:
        study = optuna.load_study(study_name="synthetic", storage=storage)
        return study.get_trials(deepcopy=False)
    finally:
        storage.engine.dispose()


def test_how_many_trials_run_at_once():
    assert concurrent.trials_at_once(2, 1) == 2
    assert concurrent.trials_at_once(8, 2) == 4
    assert concurrent.trials_at_once(3, 2) == 1  # never more processes than n_jobs
    assert concurrent.trials_at_once(1, 4) == 1


def test_two_trials_overlap_and_the_same_file_gives_the_same_trials(tmp_path):
    a = _run(write_study(tmp_path / "a", **TWO_AT_ONCE))
    b = _run(write_study(tmp_path / "b", **TWO_AT_ONCE))
    assert a.n_complete == b.n_complete == 8
    assert snapshot(sqlite_url(tmp_path / "a"), "synthetic") == \
        snapshot(sqlite_url(tmp_path / "b"), "synthetic")
    trials = _trials(tmp_path / "a")
    # Trial i + 1 was asked while trial i still ran: two in flight, in one process.
    assert all(nxt.datetime_start < cur.datetime_complete
               for cur, nxt in zip(trials, trials[1:], strict=False))
    assert len({t.user_attrs["worker"]["pid"] for t in trials}) == 1
    assert len(pd.read_csv(a.runs_csv)) == 8
    pids = {r["pid"] for t in trials for r in t.user_attrs["runs"]}
    assert len(pids) == 2 and trials[0].user_attrs["worker"]["pid"] not in pids  # loky
    assert len(calls(tmp_path / "a")) == 8  # each run computed once


def test_n_jobs_changes_what_the_sampler_saw_not_the_rules(tmp_path):
    one = _run(write_study(tmp_path / "one", **{**TWO_AT_ONCE, "n_jobs": 1}))
    two = _run(write_study(tmp_path / "two", **TWO_AT_ONCE))
    first = snapshot(sqlite_url(tmp_path / "one"), "synthetic")
    second = snapshot(sqlite_url(tmp_path / "two"), "synthetic")
    # The first proposals see no running trial either way; later ones see one more.
    assert first[0] == second[0]
    assert one.n_complete == two.n_complete == 8


def test_ctrl_c_fails_and_requeues_every_trial_in_flight(tmp_path, monkeypatch):
    path = write_study(tmp_path, **TWO_AT_ONCE)
    real, count = concurrent.run_many, {"n": 0}

    def interrupt_third(*args, **kwargs):
        count["n"] += 1
        if count["n"] == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(concurrent, "run_many", interrupt_third)
    with pytest.raises(KeyboardInterrupt):
        _run(path)
    monkeypatch.setattr(concurrent, "run_many", real)
    states = [s for _, s, _, _, _ in snapshot(sqlite_url(tmp_path), "synthetic")]
    assert "RUNNING" not in states and states.count("FAIL") == 2  # trials 2 and 3
    queued = [t for t in _trials(tmp_path) if t.state.name == "WAITING"]
    assert len(queued) == 2
    result = _run(path)
    trials = snapshot(sqlite_url(tmp_path), "synthetic")
    assert result.n_complete == 8 and [s for _, s, _, _, _ in trials].count("COMPLETE") == 8
    assert {tuple(p) for _, s, p, _, _ in trials if s == "FAIL"} <= \
        {tuple(p) for _, s, p, _, _ in trials if s == "COMPLETE"}  # both were re-run
    runs = pd.read_csv(result.runs_csv)
    assert len(runs) == 8 and not runs.duplicated(["theta", "phi", "seed"]).any()


def test_failing_trials_in_flight_stop_the_study(tmp_path):
    path = write_study(tmp_path, **TWO_AT_ONCE, max_consecutive_failures=2,
                       objective="vpopt.objective.synthetic:always_fails")
    with pytest.raises(StudyError, match="2 trials failed in a row.*synthetic failure"):
        _run(path)
    states = [(t.state.name, "error" in t.user_attrs) for t in _trials(tmp_path)]
    # Two failed with their error; the one still in flight was failed and re-queued.
    assert states.count(("FAIL", True)) == 2 and ("RUNNING", False) not in states
    assert states.count(("WAITING", False)) == states.count(("FAIL", False)) == 1


@pytest.mark.postgres
def test_trials_in_flight_send_heartbeats_on_a_server(tmp_path, monkeypatch):
    import uuid

    import psycopg
    from joblib.externals.loky import get_reusable_executor

    url = "postgresql://postgres@127.0.0.1:5432/test"
    try:
        psycopg.connect(url, connect_timeout=3).close()
    except psycopg.OperationalError as exc:
        pytest.skip(f"PostgreSQL unreachable: {exc}".splitlines()[0])
    name = f"vpopt-test-{uuid.uuid4().hex[:10]}"
    # Runs of 2.5 s and a heartbeat every second: each trial beats while it waits.
    path = write_study(tmp_path, **{**TWO_AT_ONCE, "n_trials": 4}, name=name,
                       objective="vpopt.objective.synthetic:sleepy_wrapped_peak",
                       storage__url=url, storage__heartbeat_interval=1,
                       storage__grace_period=5)
    monkeypatch.setenv("VPOPT_SYNTHETIC_SLEEP", "2.5")
    get_reusable_executor().shutdown(wait=True)  # fresh workers see the sleep
    storage = optuna.storages.RDBStorage(url)
    try:
        result = _run(path)
        trials = optuna.load_study(study_name=name, storage=storage).get_trials()
        with psycopg.connect(url) as conn:
            beats = {row[0] for row in conn.execute(
                "SELECT trial_id FROM trial_heartbeats WHERE trial_id = ANY(%s)",
                [[t._trial_id for t in trials]])}
        assert result.n_complete == 4
        assert [t.state.name for t in trials] == ["COMPLETE"] * 4  # none went stale
        assert beats == {t._trial_id for t in trials}
    finally:
        optuna.delete_study(study_name=name, storage=storage)
        storage.engine.dispose()
        get_reusable_executor().shutdown(wait=True)


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_with_two_trials_in_flight_stops_their_workers(tmp_path, signum, status):
    """Two trials' runs in loky workers, each sleeping far longer than the test waits:
    exiting means the workers were stopped, not waited for; both trials re-queued."""
    path = write_study(tmp_path, **{**TWO_AT_ONCE, "n_trials": 2},
                       objective="vpopt.objective.synthetic:sleepy_wrapped_peak")
    started = tmp_path / "runs" / "synthetic" / "started.log"
    proc = popen_cli(str(path), cwd=tmp_path, VPOPT_SYNTHETIC_SLEEP="300")
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not started.exists()
                                           or len(started.read_text().splitlines()) < 2):
        time.sleep(0.05)
    lines = started.read_text().splitlines() if started.exists() else []
    assert len(lines) == 2, proc.communicate(timeout=5)
    workers = {int(line.split()[-1]) for line in lines}
    proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == status, stderr
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(alive(pid) for pid in workers):
        time.sleep(0.05)
    assert not any(alive(pid) for pid in workers)  # no orphan left computing
    states = sorted(s for _, s, _, _, _ in snapshot(sqlite_url(tmp_path), "synthetic"))
    assert states == ["FAIL", "FAIL", "WAITING", "WAITING"]
    assert calls(tmp_path) == []
