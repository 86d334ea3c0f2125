"""The one runner of studies and grids: evaluate ``(viewpoint, seed)`` runs of a ``RunSpec``.

A run is ``spec.resolve().evaluate(spec, viewpoint, seed)`` (the ``Objective`` contract,
:mod:`vpopt.objective.base`; a finished run, found under any compute resolution its
budget admits, is returned from the cache by the objective itself).

Parallel runs use joblib's loky backend (or, inside a Dask session, joblib's dask
backend: :mod:`vpopt.experiment.compute`) with ``inner_max_num_threads=1``: each worker
process gets one BLAS/OpenMP (and so torch) thread, because several single-threaded
trainings beat one trainer fighting over the cores. Workers receive the frozen
``RunSpec`` (the objective as its ``module:attribute`` name) and resolve it themselves.
A run's record is its ``RunResult.to_dict()`` (JSON-clean) plus ``wall_s`` and ``pid``
(rows of it: :mod:`vpopt.experiment.records`). :func:`run_many` returns a study trial's
records in order and raises the first failure; :func:`iter_runs` yields a grid's as they
complete, with a failure as text so one failing run does not cancel the others.
:func:`machine_info` is the machine description a study's ``best.json`` and a grid's
``grid.json`` both record, so every report states it the same way.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import joblib
import numpy as np

from vpopt.experiment import compute
from vpopt.objective.base import RunSpec
from vpopt.objective.result import RunResult
from vpopt.scene.viewpoint import Viewpoint


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; ``platform.processor()`` elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def machine_info() -> dict[str, Any]:
    """This machine as a report states it: host, CPU, architecture, OS, CPU count, Python.

    The CPU model matters: it decides what ``auto`` precision resolves to, and so which
    numerics a run was computed with (``vpopt.objective.cache.finished_run``).
    """
    return {"node": platform.node(), "machine": platform.machine(), "cpu": cpu_model(),
            "system": f"{platform.system()} {platform.release()}",
            "cpu_count": os.cpu_count(), "python": platform.python_version()}


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def jsonable(data: Any) -> Any:
    """``data`` with numpy scalars/arrays and paths turned into JSON types."""
    return json.loads(json.dumps(data, default=_json_default))


def run_one(spec: RunSpec, viewpoint: Viewpoint, seed: int) -> dict[str, Any]:
    """Evaluate one ``(viewpoint, seed)`` of ``spec`` and return its JSON-clean record."""
    objective = spec.resolve()
    t0 = time.perf_counter()
    result = objective.evaluate(spec, viewpoint, int(seed))
    wall = time.perf_counter() - t0
    if not isinstance(result, RunResult):
        raise TypeError(f"objective {spec.objective!r} returned {type(result).__name__}, "
                        "not RunResult")
    if not math.isfinite(float(result.score)):
        raise ValueError(f"objective {spec.objective!r} returned a non-finite score "
                         f"{result.score!r} at {viewpoint.label()} seed {seed}")
    record = jsonable(result.to_dict())
    record.update(wall_s=wall, pid=os.getpid())
    return record


def safe_run(index: int, spec: RunSpec, viewpoint: Viewpoint, seed: int
             ) -> tuple[int, dict[str, Any] | None, str | None]:
    """``(index, record, None)``, or ``(index, None, error)`` if the run raised."""
    try:
        return index, run_one(spec, viewpoint, seed), None
    except Exception as exc:  # noqa: BLE001 - reported by the caller, not swallowed
        return index, None, f"{type(exc).__name__}: {exc}"[:2000]


def _parallel(func: Callable[..., Any], args: list[tuple[Any, ...]], n_jobs: int,
              ordered: bool, pool: int | None = None) -> Iterator[Any]:
    """``func(*a)`` for every ``a``: on the Dask session's cluster if one is open, else
    here when one process is asked for, else in loky (``pool`` workers when given)."""
    if compute.active() is not None:
        yield from compute.dask_parallel(func, args, ordered)
        return
    n = min((os.cpu_count() or 1) if n_jobs == -1 else n_jobs, len(args))
    if pool is not None and pool > 1:
        n = pool  # threads sharing one pool must all ask for the same size (no resize)
    elif n <= 1:  # in this process: simple to debug, and what tests of one job use
        yield from (func(*a) for a in args)
        return
    with joblib.parallel_config(backend="loky", inner_max_num_threads=1):
        parallel = joblib.Parallel(
            n_jobs=n, return_as="generator" if ordered else "generator_unordered")
        yield from parallel(joblib.delayed(func)(*a) for a in args)


def run_many(spec: RunSpec, tasks: Sequence[tuple[Viewpoint, int]], n_jobs: int, *,
             pool: int | None = None) -> list[dict[str, Any]]:
    """Records of ``tasks`` (``(viewpoint, seed)`` pairs) in order; ``n_jobs`` processes.

    ``n_jobs == 1`` (or one task) runs in this process; otherwise a reusable loky pool is
    used (started once per process). ``pool``: the size of the one loky pool that several
    threads share (concurrent trials, :mod:`vpopt.study.concurrent`); every task then
    runs in it. In a Dask session (:mod:`vpopt.experiment.compute`) every task runs on
    the cluster. The first failing run raises; with a shared ``pool`` it raises
    :class:`RunFailed` once this call's other runs have finished, because a run that
    raised inside joblib aborts the pool's workers, the other threads' runs with them
    (their trials then failed with joblib's "executor ... has been shutdown" instead of
    their own result).
    """
    args = [(spec, vp, int(seed)) for vp, seed in tasks]
    if pool is None:
        return list(_parallel(run_one, args, n_jobs, ordered=True))
    done = list(_parallel(safe_run, [(i, *a) for i, a in enumerate(args)], n_jobs,
                          ordered=True, pool=pool))
    failed = next((err for _, _, err in done if err is not None), None)
    if failed is not None:
        raise RunFailed(failed)
    return [record for _, record, _ in done]


class RunFailed(RuntimeError):
    """A run of :func:`run_many` on a shared pool raised; the message is its
    ``"<type>: <message>"``."""


def iter_runs(spec: RunSpec, tasks: Sequence[tuple[Viewpoint, int]], n_jobs: int
              ) -> Iterator[tuple[int, dict[str, Any] | None, str | None]]:
    """:func:`safe_run` results of ``tasks`` as they complete (any order)."""
    args = [(i, spec, vp, int(seed)) for i, (vp, seed) in enumerate(tasks)]
    yield from _parallel(safe_run, args, n_jobs, ordered=False)
