"""Where runs compute: loky processes on this machine, or a ``dask.distributed`` cluster.

The ``[compute]`` table of a study or grid file (:class:`ComputeConfig`)::

    [compute]
    backend = "dask"                  # default "loky": processes on this machine
    scheduler = "tcp://host:8786"     # the cluster's scheduler (``--scheduler`` overrides)

With ``backend = "dask"``, :func:`session` connects one ``distributed.Client`` for the
whole study or grid, and every run of it (the screen, the search trials, the race, the
map checks, a grid's runs) is sent to the cluster by
:func:`vpopt.experiment.runner.run_many` / ``iter_runs`` through
``joblib.parallel_config(backend="dask")``, one Dask task per run (``batch_size=1``).
Nothing else changes: the driver (the ``vpopt`` process) keeps the study's storage and
writes every table from the records the workers return. A worker lost mid-run is the
scheduler's business: it reschedules that run on another worker (up to
``distributed.scheduler.allowed-failures`` losses per run, 3 by default); the driver
sees one record per run, so nothing is counted twice, and a run that finished before the
loss was already returned, so nothing finished is lost.

Run files: the objective caches each run (and the world-model stages of a real run)
under ``runs_dir`` *as the worker sees it*. With a shared ``runs_dir`` (NFS, the usual
HPC case; a relative path is relative to each worker's working directory) any worker
reuses any finished run or stage. Without one, each worker's checkpoints are its own;
a study still loses nothing (every finished run's record is in the driver's storage),
but a grid re-run recomputes the runs that land on another worker.

This module imports neither dask nor Optuna until a Dask session starts.
"""

from __future__ import annotations

import contextlib
import re
import socket
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlsplit

from vpopt.config import doc
from vpopt.masking import MASK, mask_url

BACKENDS = ("loky", "dask")
#: seconds the driver waits for the scheduler before it says the address is unreachable
CONNECT_TIMEOUT_S = 5
_ADDRESS = re.compile(r"^[a-z][a-z0-9+.-]*://\S+$")


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(message)


@dataclass(frozen=True)
class ComputeConfig:
    """Where runs compute (the ``[compute]`` table; see :mod:`vpopt.experiment.compute`)."""

    backend: str = doc(f"where runs compute: {', '.join(BACKENDS)} (loky: processes on "
                       "this machine; dask: the dask.distributed cluster at scheduler)",
                       default="loky")
    scheduler: str = doc("dask: the scheduler's address, e.g. tcp://host:8786",
                         default="")

    def __post_init__(self) -> None:
        _require(self.backend in BACKENDS, f"compute.backend: unknown backend "
                 f"{self.backend!r}; allowed: {', '.join(BACKENDS)}")
        if self.backend == "loky":
            _require(not self.scheduler, "compute.scheduler is only for backend 'dask' "
                     f"(got scheduler {mask_url(self.scheduler)!r} with backend 'loky')")
            return
        _require(bool(self.scheduler), "compute.scheduler: backend 'dask' needs the "
                 "scheduler's address, e.g. scheduler = \"tcp://host:8786\" or --scheduler")
        _require(bool(_ADDRESS.match(self.scheduler)), "compute.scheduler must be an "
                 f"address like tcp://host:8786, got {mask_url(self.scheduler)!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-clean, with any credentials in the address masked."""
        return {"backend": self.backend, "scheduler": mask_url(self.scheduler)}


#: the Client of the Dask session in progress (None: loky); global, not thread-local,
#: so the threads of concurrent trials send their runs to the same cluster
_CLIENT: Any = None


def active() -> Any:
    """The ``distributed.Client`` of the session in progress, or ``None`` (loky)."""
    return _CLIENT


def connect(address: str) -> Any:
    """A ``distributed.Client`` on ``address``; ``ValueError`` naming it within seconds."""
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - dask is in .[dev] and .[dask]
        raise ValueError("compute.backend 'dask' needs dask.distributed: "
                         "pip install 'vpopt[dask]'") from None
    try:
        _probe(address)  # a closed port fails here in milliseconds, with nothing left over
        return Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except Exception as exc:  # OSError, TimeoutError: one readable line, address masked
        reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        secret = urlsplit(address).password
        if secret:
            reason = reason.replace(secret, MASK)
        raise ValueError(f"compute.scheduler: cannot reach the Dask scheduler at "
                         f"{mask_url(address)} within {CONNECT_TIMEOUT_S} s "
                         f"({mask_url(reason)})") from None


def _probe(address: str) -> None:
    """Open and close a TCP connection to a ``tcp://`` or ``tls://`` scheduler address."""
    parts = urlsplit(address)
    if parts.username or parts.password:
        raise ValueError("a Dask address takes no user name or password")
    if parts.scheme not in ("tcp", "tls") or not parts.hostname:
        return  # other transports are distributed's to judge
    with socket.create_connection((parts.hostname, parts.port or 8786),
                                  timeout=CONNECT_TIMEOUT_S):
        pass


@contextlib.contextmanager
def session(config: ComputeConfig) -> Iterator[Any]:
    """For the ``with`` block, send every run to ``config``'s backend; yields the Client."""
    global _CLIENT
    if config.backend == "loky":
        yield None
        return
    if _CLIENT is not None:  # nested (a study inside a benchmark's session): reuse it
        yield _CLIENT
        return
    client = connect(config.scheduler)
    _CLIENT = client
    try:
        yield client
    finally:
        _CLIENT = None
        client.close()


def cluster_slots(client: Any) -> int:
    """Runs the cluster computes at once (its workers' threads)."""
    return max(1, sum(client.ncores().values()))


def dask_parallel(func: Callable[..., Any], args: list[tuple[Any, ...]], ordered: bool
                  ) -> Iterator[Any]:
    """``func(*a)`` for every ``a`` on the session's cluster, one Dask task per run."""
    import joblib

    with joblib.parallel_config(backend="dask", client=_CLIENT,
                                wait_for_workers_timeout=60):
        parallel = joblib.Parallel(
            n_jobs=-1, batch_size=1,
            return_as="generator" if ordered else "generator_unordered")
        yield from parallel(joblib.delayed(func)(*a) for a in args)
