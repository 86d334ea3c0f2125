"""A study killed with SIGKILL mid-trial resumes to exactly N trials, no row lost or doubled."""

from __future__ import annotations

import signal
import time

import pandas as pd
import pytest
from search_helpers import alive, calls, popen_cli, run_cli, snapshot, sqlite_url, write_study


def _lines(path):
    return path.read_text().splitlines() if path.exists() else []


def test_sigkill_mid_trial_then_rerun(tmp_path):
    path = write_study(tmp_path, objective="vpopt.objective.synthetic:sleepy_wrapped_peak",
                       n_trials=4, warm_start=False, confirm__n_candidates=0,
                       sampler__n_startup_trials=2)
    log = tmp_path / "runs" / "synthetic"
    proc = popen_cli(str(path), cwd=tmp_path, VPOPT_SYNTHETIC_SLEEP="0.5")
    deadline = time.monotonic() + 60
    # Kill once one trial is complete and the next one is half-way (its first seed done,
    # its second started): its finished seed must not be recomputed by the rerun.
    while time.monotonic() < deadline and proc.poll() is None:
        if len(_lines(log / "calls.log")) >= 3 and len(_lines(log / "started.log")) >= 4:
            break
        time.sleep(0.02)
    assert proc.poll() is None, proc.communicate()
    proc.kill()
    proc.wait(timeout=10)
    url = sqlite_url(tmp_path)
    killed = [t for t in snapshot(url, "synthetic") if t[1] == "RUNNING"]
    assert len(killed) == 1, snapshot(url, "synthetic")

    rerun = run_cli(str(path), cwd=tmp_path, VPOPT_SYNTHETIC_SLEEP="0.01")
    assert rerun.returncode == 0, rerun.stderr
    trials = snapshot(url, "synthetic")
    states = [t[1] for t in trials]
    assert states.count("COMPLETE") == 4 and states.count("RUNNING") == 0
    assert trials[killed[0][0]][1] == "FAIL"
    retried = [t for t in trials if t[2] == killed[0][2] and t[1] == "COMPLETE"]
    assert len(retried) == 1  # the killed viewpoint was re-queued and finished once
    runs = pd.read_csv(tmp_path / "reports" / "synthetic" / "runs.csv")
    assert len(runs) == 4 * 2
    assert not runs.duplicated(["trial", "seed"]).any()
    assert set(runs.trial) == {t[0] for t in trials if t[1] == "COMPLETE"}
    done = calls(tmp_path)
    assert len(done) == len(set(done)) == 8  # no run computed twice, none lost


@pytest.mark.parametrize(("signum", "status", "word"), [
    (signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_interrupt_with_runs_in_worker_processes_exits_and_requeues(tmp_path, signum,
                                                                     status, word):
    """Ctrl-C or SIGTERM while a trial's two seeds run in loky workers: exit promptly
    with 130 / 143, the interrupted viewpoint re-queued, the workers gone."""
    path = write_study(tmp_path, objective="vpopt.objective.synthetic:sleepy_wrapped_peak",
                       n_trials=2, n_jobs=2, warm_start=False, confirm__n_candidates=0,
                       sampler__n_startup_trials=2)
    log = tmp_path / "runs" / "synthetic"
    # Each run sleeps far longer than the test waits: exiting means the workers were
    # stopped, not waited for.
    proc = popen_cli(str(path), cwd=tmp_path, VPOPT_SYNTHETIC_SLEEP="300")
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(_lines(log / "started.log")) < 2:
        time.sleep(0.05)
    assert len(_lines(log / "started.log")) == 2, proc.communicate(timeout=5)
    workers = {int(line.split()[-1]) for line in _lines(log / "started.log")}
    proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == status, stderr
    assert f"{word}; completed work is saved" in stderr
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(alive(pid) for pid in workers):
        time.sleep(0.05)
    assert not any(alive(pid) for pid in workers)  # no orphan left computing
    states = [t[1] for t in snapshot(sqlite_url(tmp_path), "synthetic")]
    assert states == ["FAIL", "WAITING"]  # the interrupted viewpoint is queued to go first
    assert calls(tmp_path) == []  # nothing half-done was recorded as computed
