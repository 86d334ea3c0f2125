"""Several trials at once in one process: ``n_jobs // seeds_per_trial`` in flight.

A study with ``n_jobs = N`` and ``s`` seeds a trial keeps ``k = N // s`` trials running
(``k = 1``: the plain loop of :mod:`vpopt.study.trials`, unchanged). This process asks
the sampler for each new trial while the others run, exactly as ``k`` workers on one
server storage would: the running trials are in the storage as RUNNING, and the
sphere sampler puts them in its model as kriging-believer points. The ``k * s`` runs in
flight share one loky pool of that size (or go to the Dask cluster, if the study has
one: :mod:`vpopt.experiment.compute`); a thread per trial waits on its runs.

Deterministic: trials are *told* in the order they were asked. A trial that finishes
before an older one waits in memory until the older one is told, and a new trial is
asked only when one is told. So the ``i``-th trial this process asks sees trials up to
``i - k`` finished and the ``k - 1`` after them running, whatever the run times: the same
file and ``n_jobs`` give the same trials twice (``tests/search/test_concurrent_trials.py``).
Another ``n_jobs`` gives other trials (the sampler sees other running points): that is
the price of concurrency, measured in ``benchmarks/bench_scale.py``. The cost of telling in
order is idle slots when run times differ; the objective's run cache means a result held
in memory when the driver is killed is not recomputed (its runs are on disk).

The rules of :mod:`vpopt.study.trials` hold here too: no trial starts once COMPLETE +
RUNNING reach ``n_trials``, a surplus trial is failed before it runs, each trial records
its owner before it samples and its runs only when all are done, a failing trial is
FAIL with ``user_attrs["error"]``, Ctrl-C fails and re-queues every trial in flight.
On a server storage this loop sends each running trial's heartbeat itself.
"""

from __future__ import annotations

import os
import warnings
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from vpopt.experiment import compute
from vpopt.experiment.runner import run_many
from vpopt.search.space import suggest_viewpoint
from vpopt.search.storage import fail_stale, retry_trial, worker_info


def processes(n_jobs: int) -> int:
    """``n_jobs`` as a count: ``-1`` is every core here, or every thread of the cluster."""
    if n_jobs != -1:
        return n_jobs
    client = compute.active()
    return compute.cluster_slots(client) if client is not None else os.cpu_count() or 1


def trials_at_once(n_jobs: int, seeds_per_trial: int) -> int:
    """How many trials one process runs at once: ``max(1, n_jobs // seeds_per_trial)``."""
    return max(1, processes(n_jobs) // seeds_per_trial)


def _stop_local_workers() -> None:
    """Kill the loky workers of the runs in flight (a Dask cluster's runs end with the
    driver's client); what they had finished is in the run cache."""
    if compute.active() is None:
        from joblib.externals.loky import reusable_executor

        # The pool itself: get_reusable_executor() with other arguments than the runner's
        # would first wait for the running jobs (what joblib's own abort does, by hand).
        executor = getattr(reusable_executor, "_executor", None)
        if executor is not None:
            executor.shutdown(wait=False, kill_workers=True)


@dataclass
class _Flight:
    trial: optuna.Trial
    future: Future


class ConcurrentTrials:
    """Runs ``width`` trials of ``loop``'s study at once (see the module docstring).

    ``loop`` is the ``vpopt.study.trials.TrialLoop`` that chose this class; it is not
    imported here, so the two modules do not import each other."""

    def __init__(self, loop: Any, width: int, storage: Any = None) -> None:
        self.loop, self.width = loop, width
        self.study, self.config = loop.study, loop.config
        self.pool = width * len(loop.seeds)
        interval = getattr(storage, "get_heartbeat_interval", lambda: None)()
        self.storage, self.beat = storage, interval
        self.flights: deque[_Flight] = deque()

    def run(self, bar: Any) -> bool:
        """Until N COMPLETE (True) or until the rest is running elsewhere (False)."""
        n, failures = self.config.n_trials, 0
        with ThreadPoolExecutor(self.width, thread_name_prefix="vpopt-trial") as threads:
            try:
                while True:
                    fail_stale(self.study)
                    complete, running = self.loop._tally(bar)
                    if complete >= n and not self.flights:
                        return True
                    if complete + running < n and len(self.flights) < self.width:
                        self._start(threads)
                        continue
                    if not self.flights:
                        self.loop.note = (f"{running} trial(s) running in other workers "
                                          "complete the study; rerun later to finish it "
                                          "if they die")
                        return False
                    failures = self.loop._check_failure(self._retire(), failures)
            except BaseException:
                self._abandon()
                threads.shutdown(wait=False, cancel_futures=True)
                _stop_local_workers()  # so the threads waiting on them end at once
                raise

    def _start(self, threads: ThreadPoolExecutor) -> None:
        with warnings.catch_warnings():  # this loop sends the heartbeats (_retire)
            warnings.filterwarnings("ignore", message="Heartbeat of storage is supposed")
            trial = self.study.ask()
        trial.set_user_attr("worker", worker_info())
        if self.loop._is_surplus(trial):
            trial.set_user_attr("vpopt_surplus", True)
            self.study.tell(trial, state=TrialState.FAIL)
            return
        vp = suggest_viewpoint(trial, self.config)
        trial.set_user_attr("viewpoint", vp.to_dict())
        trial.set_user_attr("sampler", self.config.sampler.name)
        tasks = [(vp, s) for s in self.loop.seeds]
        future = threads.submit(run_many, self.config.run_spec(), tasks, self.config.n_jobs,
                                pool=self.pool)
        self.flights.append(_Flight(trial, future))

    def _retire(self) -> FrozenTrial:
        """Wait for the oldest trial in flight (heartbeats meanwhile), then tell it."""
        flight = self.flights[0]
        while not wait([flight.future], timeout=self.beat).done:
            for other in self.flights:  # a server storage: say they are all alive
                self.storage.record_heartbeat(other.trial._trial_id)
        trial, exc = flight.trial, flight.future.exception()
        if isinstance(exc, KeyboardInterrupt):
            raise exc  # still in flight: failed and re-queued by _abandon
        self.flights.popleft()
        if exc is not None:
            trial.set_user_attr("error", f"{type(exc).__name__}: {exc}"[:2000])
            self.study.tell(trial, state=TrialState.FAIL)
        else:
            records = flight.future.result()
            scores = np.array([r["score"] for r in records], dtype=float)
            trial.set_user_attr("score_sd",
                                float(scores.std(ddof=1)) if len(scores) > 1 else 0.0)
            trial.set_user_attr("runs", records)
            self.study.tell(trial, float(scores.mean()))
        return self.loop._frozen(trial.number)

    def _abandon(self) -> None:
        """Ctrl-C (or any crash): fail every trial in flight and queue it again."""
        while self.flights:
            trial = self.flights.popleft().trial
            frozen = self.loop._frozen(trial.number)
            if frozen.state == TrialState.RUNNING:
                self.study.tell(trial.number, state=TrialState.FAIL)
                retry_trial(self.study, frozen)
