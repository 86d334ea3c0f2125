"""A study's storage: SQLite for one process, a server database for many workers.

- SQLite (the default, ``sqlite:///reports/<study>/study.db``) must not be written by two
  processes at once. :func:`open_storage` takes an exclusive ``flock`` on
  ``study.db.lock`` (holding the owner's pid) and refuses to open a database another
  live process holds. The kernel drops the lock when its holder dies, even by SIGKILL, so
  there are no stale locks to clean up. Holding it also proves every RUNNING trial in
  the file belongs to a dead process.
- A server database (``postgresql://...``) is shared: every process that runs the same
  study file against it joins the same study. Running trials send heartbeats
  (``StorageConfig.heartbeat_interval``); one silent for ``grace_period`` seconds is
  failed and re-queued by ``optuna.storages.RetryHeartbeatStaleTrialCallback``.

Every trial records its owner (``user_attrs["worker"]``: host, pid, a per-process id)
before it samples anything, so :func:`recover_dead_trials` can fail and re-queue a
RUNNING trial left by a killed process on this host at once, without waiting for its
heartbeat to go stale.

What the storage holds is read back here too: :func:`complete_trials` (the points and
values a model is fitted to), :func:`trial_runs` (the trials' per-seed run records) and
:func:`attr_runs` (the runs a later stage stores as study user attributes).
"""

from __future__ import annotations

import contextlib
import os
import random
import socket
import sqlite3
import time
import uuid
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import optuna
from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback
from optuna.trial import FrozenTrial, TrialState

from vpopt.search.space import PAN, RADIUS, TILT, Zone

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None  # type: ignore[assignment]

_PROCESS_ID = uuid.uuid4().hex[:8]


def worker_info() -> dict[str, Any]:
    """This process as a trial owner: ``{"host", "pid", "id"}`` (id survives pid reuse)."""
    return {"host": socket.gethostname(), "pid": os.getpid(), "id": _PROCESS_ID}


def worker_label(info: dict[str, Any]) -> str:
    return f"{info.get('host', '?')}:{info.get('pid', '?')}"


def mask_url(url: str) -> str:
    """``url`` with its password replaced by ``***`` (for logs and best.json)."""
    from sqlalchemy.engine import make_url

    try:
        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # an unparsable URL is reported elsewhere; never leak it whole
        return url.split("@")[-1]


def sqlite_path(url: str) -> Path | None:
    """The database file of an ``sqlite:///`` URL (None for servers and ``:memory:``)."""
    from sqlalchemy.engine import make_url

    parsed = make_url(url)
    if parsed.get_backend_name() != "sqlite" or parsed.database in (None, "", ":memory:"):
        return None
    return Path(parsed.database)


@dataclass
class StorageHandle:
    """An open storage; ``exclusive`` when this process alone may touch it (SQLite lock)."""

    storage: RDBStorage
    url: str
    exclusive: bool
    lock_file: IO[str] | None = field(default=None, repr=False)

    @property
    def masked_url(self) -> str:
        return mask_url(self.url)


def _lock(db: Path) -> IO[str] | None:
    if fcntl is None:  # pragma: no cover
        warnings.warn("no fcntl: cannot stop two processes sharing one SQLite study",
                      stacklevel=3)
        return None
    path = db.with_name(db.name + ".lock")
    fh = open(path, "a+", encoding="utf-8")  # noqa: SIM115 - held until the study ends
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        owner = fh.read().strip() or "another process"
        fh.close()
        raise ValueError(
            f"{db} is in use by {owner}; SQLite cannot be shared by several processes. "
            "Wait for it to finish, or use --storage postgresql://... to run several "
            "workers on one study") from None
    fh.seek(0)
    fh.truncate()
    fh.write(f"pid {os.getpid()} on {socket.gethostname()}\n")
    fh.flush()
    return fh


class _SQLiteConnection(sqlite3.Connection):
    """WAL journal with ``synchronous=NORMAL``: a commit costs microseconds, not an fsync.

    Safe against a killed process (the case that matters here); only a power cut can
    lose the last commits. WAL also lets optuna-dashboard read while a study writes.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.execute("PRAGMA journal_mode=WAL")
        self.execute("PRAGMA synchronous=NORMAL")


def _rdb(url: str, cfg: Any, sqlite: bool) -> RDBStorage:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        if sqlite:
            args = {"timeout": 60, "factory": _SQLiteConnection}
            return RDBStorage(url, engine_kwargs={"connect_args": args})
        return RDBStorage(
            url, engine_kwargs={"pool_pre_ping": True},
            heartbeat_interval=cfg.heartbeat_interval, grace_period=cfg.grace_period,
            heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback())


def _connect(url: str, cfg: Any, sqlite: bool, attempts: int = 4) -> RDBStorage:
    """An RDBStorage; retried, because workers starting together on a fresh server
    database race to create Optuna's tables ("relation ... already exists")."""
    for attempt in range(attempts):
        try:
            return _rdb(url, cfg, sqlite=sqlite)
        except Exception as exc:  # sqlalchemy errors: make them one readable line
            if attempt + 1 < attempts and not sqlite:
                time.sleep(0.5 + random.random())
                continue
            reason = str(getattr(exc, "orig", exc)).strip().splitlines()[0]
            raise ValueError(f"cannot open storage {mask_url(url)}: {reason}") from None
    raise AssertionError("unreachable")


@contextlib.contextmanager
def open_storage(url: str, cfg: Any) -> Iterator[StorageHandle]:
    """Open ``url`` (``cfg`` is a ``StorageConfig``); ``ValueError`` if locked/unreachable."""
    db = sqlite_path(url)
    lock = None
    if db is not None:
        db.parent.mkdir(parents=True, exist_ok=True)
        lock = _lock(db)
    try:
        storage = _connect(url, cfg, sqlite=db is not None)
        handle = StorageHandle(storage, url, exclusive=lock is not None, lock_file=lock)
        try:
            yield handle
        finally:
            storage.remove_session()
            storage.engine.dispose()
    finally:
        if lock is not None:
            lock.close()  # closing the descriptor releases the flock


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def retry_trial(study: optuna.Study, trial: FrozenTrial) -> None:
    """Queue a failed trial's parameters again (the heartbeat callback's bookkeeping)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        RetryHeartbeatStaleTrialCallback()(study, trial)


def _is_dead(trial: FrozenTrial, exclusive: bool) -> bool:
    if exclusive:
        return True
    owner = trial.user_attrs.get("worker") or {}
    me = worker_info()
    if owner.get("host") != me["host"] or owner.get("id") == me["id"]:
        return False
    return not _pid_alive(int(owner.get("pid", -1)))


def recover_dead_trials(study: optuna.Study, exclusive: bool) -> list[int]:
    """Fail every RUNNING trial whose process is gone and re-queue it; their numbers.

    ``exclusive`` (this process holds the SQLite lock): every RUNNING trial is dead.
    Otherwise only trials owned by a dead pid on this host; other hosts' trials are
    left to the heartbeat.
    """
    done = []
    for trial in study.get_trials(deepcopy=True, states=(TrialState.RUNNING,)):
        if not _is_dead(trial, exclusive):
            continue
        try:
            study.tell(trial.number, state=TrialState.FAIL)
        except (RuntimeError, ValueError):  # finished meanwhile by someone else
            continue
        retry_trial(study, trial)  # params, distributions and attrs are what it copies
        done.append(trial.number)
    return done


def fail_stale(study: optuna.Study) -> None:
    """Optuna's heartbeat check (a no-op for SQLite, which runs without heartbeats)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        optuna.storages.fail_stale_trials(study)


def complete_trials(study: optuna.Study, zone: Zone
                    ) -> tuple[np.ndarray, np.ndarray, list[FrozenTrial]]:
    """The COMPLETE trials by number: their ``[theta, phi, radius]`` points (a fixed
    radius is ``zone``'s), their values, and the trials."""
    trials = sorted(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)),
                    key=lambda t: t.number)
    r0 = zone.radius[0]
    points = np.array([[t.params[PAN], t.params[TILT], t.params.get(RADIUS, r0)]
                       for t in trials]).reshape(-1, 3)
    return points, np.array([t.value for t in trials], dtype=float), trials


def trial_runs(study: optuna.Study) -> Iterator[dict[str, Any]]:
    """The search's runs, as ``{stage: "search", trial, candidate, worker, datetime,
    record}``: every COMPLETE trial's per-seed records (``user_attrs["runs"]``), by trial."""
    trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    for t in sorted(trials, key=lambda t: t.number):
        worker = t.user_attrs.get("worker") or {}
        when = t.datetime_complete.isoformat() if t.datetime_complete else ""
        for record in t.user_attrs.get("runs", []):
            yield {"stage": "search", "trial": t.number, "candidate": "",
                   "worker": worker, "datetime": when, "record": record}


def attr_runs(study: optuna.Study, stage: str, keys: list[str],
              candidate: Callable[[dict[str, Any]], str] = lambda item: ""
              ) -> Iterator[dict[str, Any]]:
    """The runs a later stage stored as study user attributes ``keys`` (in that order,
    each ``{"record", "worker", "datetime", ...}``), in :func:`trial_runs`' form."""
    attrs = study.user_attrs
    for key in keys:
        item = attrs[key]
        yield {"stage": stage, "trial": None, "candidate": candidate(item),
               "worker": item.get("worker") or {}, "datetime": item.get("datetime", ""),
               "record": item["record"]}
