"""One storage suite, run against both backends a study can use: SQLite and PostgreSQL.

Like Optuna's ``testing/pytest_storages.py``: every test takes the ``storage_url``
fixture, parametrised over ``sqlite`` (a file under ``tmp_path``, exclusive) and
``postgresql`` (the local server, shared; skipped where it is unreachable).
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
import uuid

import optuna
import pytest
from optuna.distributions import FloatDistribution
from optuna.trial import TrialState

from vpopt.search.config import StorageConfig
from vpopt.search.storage import (
    fail_stale,
    mask_url,
    open_storage,
    recover_dead_trials,
    worker_info,
)
from vpopt.study.tables import SEEDS_ATTR, tables

PG_URL = "postgresql://postgres@127.0.0.1:5432/test"
CONFIG = StorageConfig(heartbeat_interval=1, grace_period=30)
pytestmark = pytest.mark.filterwarnings("ignore:Heartbeat of storage:UserWarning")
DIST = {"theta": FloatDistribution(0, 360), "phi": FloatDistribution(10, 85)}


def _postgres_or_skip() -> str:
    import psycopg

    try:
        psycopg.connect(PG_URL, connect_timeout=3).close()
    except psycopg.OperationalError as exc:
        pytest.skip(f"PostgreSQL at {PG_URL} unreachable: {exc}".splitlines()[0])
    return PG_URL


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def storage_url(request, tmp_path):
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'study.db'}"
    return _postgres_or_skip()


@pytest.fixture
def study_name(storage_url):
    name = f"vpopt-test-{uuid.uuid4().hex[:10]}"
    yield name
    with open_storage(storage_url, CONFIG) as handle, contextlib.suppress(KeyError):
        optuna.delete_study(study_name=name, storage=handle.storage)  # KeyError: none made


def _record(theta: float, phi: float, seed: int, score: float) -> dict:
    return {"viewpoint": {"theta": theta, "phi": phi, "radius": 1.8}, "seed": seed,
            "score": score, "budget": {"name": "smoke"}, "curve": [[0, score], [5, score]],
            "objective": "x:y", "cache_key": f"k{seed}", "status": "ok"}


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_runs_survive_a_reopen_and_make_the_tables(storage_url, study_name):
    with open_storage(storage_url, CONFIG) as handle:
        study = optuna.create_study(study_name=study_name, storage=handle.storage,
                                    direction="maximize")
        study.set_user_attr(SEEDS_ATTR, [11, 22])
        trial = study.ask(DIST)
        trial.set_user_attr("worker", worker_info())
        trial.set_user_attr("runs", [_record(trial.params["theta"], trial.params["phi"], s,
                                             -float(s)) for s in (11, 22)])
        study.tell(trial, -16.5)
    with open_storage(storage_url, CONFIG) as handle:
        study = optuna.load_study(study_name=study_name, storage=handle.storage)
        runs, curves = tables(study)
    assert list(runs["seed"]) == [11, 22] and list(runs["seed_index"]) == [0, 1]
    assert set(runs["stage"]) == {"search"} and list(runs["trial"]) == [0, 0]
    assert len(curves) == 4 and set(curves["seed"]) == {11, 22}


def test_only_sqlite_is_exclusive(storage_url, study_name):
    with open_storage(storage_url, CONFIG) as handle:
        sqlite = storage_url.startswith("sqlite")
        assert handle.exclusive is sqlite
        if sqlite:
            with pytest.raises(ValueError, match="in use by pid"), \
                    open_storage(storage_url, CONFIG):
                pass
        else:  # a server database is shared: a second worker joins
            with open_storage(storage_url, CONFIG) as other:
                assert not other.exclusive


def test_a_dead_workers_running_trial_is_failed_and_requeued(storage_url, study_name):
    with open_storage(storage_url, CONFIG) as handle:
        study = optuna.create_study(study_name=study_name, storage=handle.storage)
        mine = study.ask(DIST)
        mine.set_user_attr("worker", worker_info())
        dead = study.ask(DIST)
        dead.set_user_attr("worker", {**worker_info(), "pid": _dead_pid(), "id": "gone"})
        recovered = recover_dead_trials(study, handle.exclusive)
        fail_stale(study)  # the heartbeat check must not touch a live trial on either
        states = {t.number: t.state for t in study.get_trials()}
    # Holding the SQLite lock proves every RUNNING trial dead; a server spares live ones.
    expect = [mine.number, dead.number] if handle.exclusive else [dead.number]
    assert recovered == expect
    assert states[dead.number] == TrialState.FAIL
    assert states[mine.number] == (TrialState.FAIL if handle.exclusive else TrialState.RUNNING)
    waiting = [n for n, s in states.items() if s == TrialState.WAITING]
    assert len(waiting) == len(expect)  # each recovered trial queued once again


def test_masked_url_hides_the_password(storage_url):
    url = storage_url.replace("postgres@", "postgres:secret@")
    assert "secret" not in mask_url(url)
