"""``[compute] backend = "dask"``: studies and grids on a real ``LocalCluster``.

Two worker processes of one thread each, started by the tests; the driver (pytest's
process) keeps the storage. Compared with loky: the same records, tables and answer.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import optuna
import pandas as pd
import pytest
from search_helpers import ROOT, run_cli, snapshot, sqlite_url, write_study

from vpopt.experiment.grid import run_grid
from vpopt.experiment.grid_config import load_grid
from vpopt.study.config import load_study
from vpopt.study.run import run_study

distributed = pytest.importorskip("distributed")

#: what differs between two runs of the same record: timings, processes and folders
VOLATILE = {"wall_s", "pid", "timings", "run_dir", "compute_s", "worker",
            "datetime_complete", "cached"}
STUDY = dict(n_trials=6, n_jobs=2, seeds_per_trial=2, warm_start=False,
             sampler__n_startup_trials=3, confirm__n_candidates=2, confirm__seeds=3)


@pytest.fixture
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=40) as local:
        yield local


def _records(tmp_path: Path) -> list[dict]:
    storage = optuna.storages.RDBStorage(sqlite_url(tmp_path))
    try:
        study = optuna.load_study(study_name="synthetic", storage=storage)
        runs = [r for t in study.get_trials(deepcopy=False) for r in t.user_attrs.get("runs", [])]
    finally:
        storage.engine.dispose()
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in runs]


def _answer(result) -> dict:
    report = json.loads(result.best_json.read_text())
    report.pop("provenance")
    return report


def _table(path: Path) -> pd.DataFrame:
    frame = pd.read_csv(path)
    return frame.drop(columns=[c for c in frame.columns if c in VOLATILE])


def test_a_study_on_dask_equals_the_loky_study(tmp_path, cluster):
    loky = run_study(load_study(write_study(tmp_path / "loky", **STUDY)), progress=False)
    dask = run_study(load_study(write_study(tmp_path / "dask", **STUDY),
                                {"scheduler": cluster.scheduler_address}), progress=False)
    assert snapshot(sqlite_url(tmp_path / "loky"), "synthetic") == \
        snapshot(sqlite_url(tmp_path / "dask"), "synthetic")
    assert _records(tmp_path / "loky") == _records(tmp_path / "dask")
    assert _answer(loky) == _answer(dask)
    assert _table(loky.runs_csv).equals(_table(dask.runs_csv))
    # The runs computed in the cluster's worker processes, the tables in this one.
    storage = optuna.storages.RDBStorage(sqlite_url(tmp_path / "dask"))
    study = optuna.load_study(study_name="synthetic", storage=storage)
    pids = {r["pid"] for t in study.get_trials() for r in t.user_attrs["runs"]}
    storage.engine.dispose()
    with distributed.Client(cluster) as client:
        workers = set(client.run(os.getpid).values())
    assert pids <= workers and os.getpid() not in pids
    provenance = json.loads(dask.best_json.read_text())["provenance"]["config"]["compute"]
    assert provenance == {"backend": "dask", "scheduler": cluster.scheduler_address}


def _grid_file(folder: Path, objective: str = "vpopt.objective.synthetic:wrapped_peak",
               seeds: int = 2) -> Path:
    folder.mkdir(parents=True)
    path = folder / "g.toml"
    path.write_text(f'name = "syn"\nobjective = "{objective}"\nseeds = {seeds}\n'
                    f'runs_dir = "{folder / "runs"}"\nreports_dir = "{folder / "reports"}"\n'
                    '[grid]\nthetas = [0, 45, 90]\nphis = [30, 45]\n'
                    '[budget]\npreset = "smoke"\n')
    return path


def test_a_grid_on_dask_equals_the_loky_grid(tmp_path, cluster):
    results = []
    for backend in ("loky", "dask"):
        path = _grid_file(tmp_path / backend)
        flags = {"n_jobs": 2} | ({"scheduler": cluster.scheduler_address}
                                 if backend == "dask" else {})
        results.append(run_grid(load_grid(path, flags), progress=False))
    loky, dask = results
    assert [{k: v for k, v in r.items() if k not in VOLATILE} for r in loky.records] == \
        [{k: v for k, v in r.items() if k not in VOLATILE} for r in dask.records]
    assert _table(loky.runs_csv).equals(_table(dask.runs_csv))
    assert (loky.curves_csv.read_bytes() == dask.curves_csv.read_bytes())


def _kill_a_worker_mid_run(runs: Path, killed: list[int], stop: threading.Event) -> None:
    """Once a run has started and not finished, SIGKILL the worker process running it."""
    started, finished = runs / "synthetic" / "started.log", runs / "synthetic" / "calls.log"
    while not stop.is_set():
        lines = started.read_text().splitlines() if started.exists() else []
        done = {ln.split()[0] for ln in finished.read_text().splitlines()} \
            if finished.exists() else set()
        busy = [ln.split() for ln in lines[2:] if ln.split()[0] not in done]
        if busy:
            killed.append(int(busy[0][-1]))
            os.kill(killed[0], signal.SIGKILL)
            return
        time.sleep(0.02)


def test_a_killed_worker_loses_nothing_and_counts_nothing_twice(tmp_path, cluster):
    path = write_study(tmp_path, objective="vpopt.objective.synthetic:sleepy_wrapped_peak",
                       **{**STUDY, "n_trials": 6, "seeds_per_trial": 1,
                          "confirm__n_candidates": 0})
    killed: list[int] = []
    stop = threading.Event()
    killer = threading.Thread(target=_kill_a_worker_mid_run,
                              args=(tmp_path / "runs", killed, stop), daemon=True)
    killer.start()
    try:
        result = run_study(load_study(path, {"scheduler": cluster.scheduler_address}),
                           progress=False)
    finally:
        stop.set()
    assert killed, "no run was caught in flight"
    states = [s for _, s, _, _, _ in snapshot(sqlite_url(tmp_path), "synthetic")]
    assert states == ["COMPLETE"] * 6 and result.finished
    started = (tmp_path / "runs" / "synthetic" / "started.log").read_text().splitlines()
    assert any(ln.split()[-1] == str(killed[0]) for ln in started)  # it died mid-run ...
    finished = (tmp_path / "runs" / "synthetic" / "calls.log").read_text().splitlines()
    assert len(finished) == 6 and len({ln.split()[0] for ln in finished}) == 6  # ... rerun
    runs = pd.read_csv(result.runs_csv)
    assert len(runs) == 6 and not runs.duplicated(["theta", "phi", "seed"]).any()


def test_a_wrong_scheduler_address_fails_naming_it(tmp_path):
    path = write_study(tmp_path, **STUDY)
    with pytest.raises(ValueError, match=r"cannot reach the Dask scheduler at "
                                         r"tcp://127\.0\.0\.1:9 within"):
        run_study(load_study(path, {"scheduler": "tcp://127.0.0.1:9"}), progress=False)
    assert not (tmp_path / "reports" / "synthetic" / "study.db").exists()  # nothing opened
    done = run_cli(str(path), "--scheduler", "tcp://127.0.0.1:9", cwd=ROOT, timeout=60)
    lines = done.stderr.strip().splitlines()
    assert done.returncode != 0 and len(lines) == 1 and "tcp://127.0.0.1:9" in lines[0]


def _same_run(records: list[dict], folder: Path) -> list[dict]:
    """Records less what measures the machine (timings, frame rates) and the folder."""
    out = json.loads(json.dumps(records).replace(str(folder), "FOLDER"))
    for r in out:
        r.get("controller", {}).pop("frames_per_s", None)
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in out]


@pytest.mark.slow
def test_a_real_smoke_grid_on_dask_equals_the_loky_grid(tmp_path, cluster):
    """The real objective (world model, CMA-ES) at the smoke budget: 2 views x 1 seed."""
    results = []
    for backend in ("loky", "dask"):
        path = _grid_file(tmp_path / backend, objective="vpopt.objective:evaluate", seeds=1)
        path.write_text(path.read_text().replace("thetas = [0, 45, 90]", "thetas = [90]"))
        flags = {"n_jobs": 2} | ({"scheduler": cluster.scheduler_address}
                                 if backend == "dask" else {})
        results.append(run_grid(load_grid(path, flags), progress=False))
    loky, dask = results
    assert len(loky.records) == len(dask.records) == 2 and not loky.failures
    assert _same_run(loky.records, tmp_path / "loky") == _same_run(dask.records,
                                                                   tmp_path / "dask")
    assert _table(loky.runs_csv).equals(_table(dask.runs_csv))
    assert loky.curves_csv.read_bytes() == dask.curves_csv.read_bytes()


def test_a_killed_driver_resumes_on_dask(tmp_path, cluster):
    """SIGKILL the ``vpopt study`` process with trials in flight on the cluster; a rerun
    fails and re-queues them, and ends with every trial COMPLETE, no run counted twice."""
    from search_helpers import popen_cli

    path = write_study(tmp_path, objective="vpopt.objective.synthetic:sleepy_wrapped_peak",
                       **{**STUDY, "seeds_per_trial": 1, "confirm__n_candidates": 0})
    log = tmp_path / "runs" / "synthetic" / "calls.log"
    proc = popen_cli(str(path), "--scheduler", cluster.scheduler_address, cwd=tmp_path)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and proc.poll() is None:
        if log.exists() and len(log.read_text().splitlines()) >= 2:
            break
        time.sleep(0.02)
    assert proc.poll() is None, proc.communicate()
    proc.kill()
    proc.wait(timeout=10)
    states = [s for _, s, _, _, _ in snapshot(sqlite_url(tmp_path), "synthetic")]
    assert "RUNNING" in states  # trials were in flight when the driver died
    rerun = run_cli(str(path), "--scheduler", cluster.scheduler_address, cwd=tmp_path)
    assert rerun.returncode == 0, rerun.stderr
    trials = snapshot(sqlite_url(tmp_path), "synthetic")
    assert [s for _, s, _, _, _ in trials].count("COMPLETE") == 6
    assert "RUNNING" not in [s for _, s, _, _, _ in trials]
    runs = pd.read_csv(tmp_path / "reports" / "synthetic" / "runs.csv")
    assert len(runs) == 6 and not runs.duplicated(["theta", "phi", "seed"]).any()
