"""The trial loop: one viewpoint per trial, its seeds in parallel, until N are COMPLETE.

With ``n_jobs >= 2 * seeds_per_trial`` several trials run at once instead
(:mod:`vpopt.study.concurrent`, under the same rules); what follows is the loop of one.

Each iteration runs ``study.optimize(..., n_trials=1)``, which gives Optuna's heartbeat
thread and stale-trial check on server storages for free, and then counts: the loop
ends when the study holds ``n_trials`` COMPLETE trials, whoever ran them. Rules that keep
"exactly N, none lost, none twice" true with several workers and with kills:

- A worker does not start a trial when COMPLETE + RUNNING already reach N.
- Right after ``ask`` a trial checks its rank among COMPLETE and RUNNING trials; if two
  workers asked at the same moment, the later number is *surplus*: it is marked FAIL
  (``user_attrs["vpopt_surplus"]``) before anything is evaluated.
- Each trial records its owner (``user_attrs["worker"]``) before it samples, and its
  per-seed run records (``user_attrs["runs"]``) only once all seeds are done, so only
  COMPLETE trials carry results.
- Ctrl-C: Optuna marks the trial FAIL, this loop re-queues its parameters (WAITING, as
  ``RetryHeartbeatStaleTrialCallback`` does) and re-raises; the next run pops it first.
  SIGKILL leaves the trial RUNNING; ``storage.recover_dead_trials`` handles it at start.
- An objective that raises fails its trial (``user_attrs["error"]``) and the loop goes
  on, unless ``max_consecutive_failures`` trials fail in a row (:class:`StudyError`).
"""

from __future__ import annotations

import logging
import sys

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState
from tqdm import tqdm

from vpopt.experiment.runner import run_many
from vpopt.search.space import suggest_viewpoint
from vpopt.search.storage import fail_stale, retry_trial, worker_info
from vpopt.study.concurrent import ConcurrentTrials, trials_at_once
from vpopt.study.config import StudyConfig


class StudyError(RuntimeError):
    """The study cannot go on (e.g. the objective keeps failing)."""


class _Surplus(Exception):
    """This trial would exceed n_trials (another worker asked at the same moment)."""


class _QuietExpectedFailures(logging.Filter):
    """Drop Optuna's traceback warnings for Ctrl-C and surplus trials (not errors)."""

    def __init__(self) -> None:
        super().__init__()
        self._skip_next = False

    def filter(self, record: logging.LogRecord) -> bool:
        if self._skip_next and "failed with value" in record.getMessage():
            self._skip_next = False
            return False
        exc = record.exc_info
        if exc and exc[0] is not None and issubclass(exc[0], KeyboardInterrupt | _Surplus):
            self._skip_next = True
            return False
        return True


class TrialLoop:
    """Runs trials of ``study`` for ``config`` with the search ``seeds`` (see module doc)."""

    def __init__(self, study: optuna.Study, config: StudyConfig, seeds: list[int],
                 progress: bool = True, storage: object = None) -> None:
        self.study, self.config, self.seeds = study, config, list(seeds)
        self.progress, self.storage = progress, storage
        self.note = ""
        self._current: int | None = None

    def run(self) -> bool:
        """Run until N COMPLETE (True) or until the rest is running elsewhere (False)."""
        n = self.config.n_trials
        failures = 0
        # ``initial``: trials done before this run do not count toward the rate/ETA.
        done = len(self.study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
        bar = tqdm(total=n, initial=min(done, n), desc=f"study {self.config.name}",
                   unit="trial", disable=not self.progress, file=sys.stderr,
                   dynamic_ncols=True)
        optuna_log, quiet = logging.getLogger("optuna.study._optimize"), _QuietExpectedFailures()
        optuna_log.addFilter(quiet)
        width = trials_at_once(self.config.n_jobs, len(self.seeds))
        try:
            if width > 1:  # several trials at once: vpopt.study.concurrent
                return ConcurrentTrials(self, width, self.storage).run(bar)
            while True:
                fail_stale(self.study)
                complete, running = self._tally(bar)
                if complete >= n:
                    return True
                if complete + running >= n:
                    self.note = (f"{running} trial(s) running in other workers complete "
                                 "the study; rerun later to finish it if they die")
                    return False
                trial = self._one_trial()
                failures = self._check_failure(trial, failures)
        finally:
            optuna_log.removeFilter(quiet)
            bar.close()

    def _tally(self, bar: tqdm) -> tuple[int, int]:
        trials = self.study.get_trials(deepcopy=False)
        done = [t for t in trials if t.state == TrialState.COMPLETE]
        running = sum(t.state == TrialState.RUNNING for t in trials)
        if done:
            bar.set_postfix(best=f"{max(t.value for t in done):.4g}", refresh=False)
        bar.update(min(len(done), bar.total) - bar.n)
        return len(done), running

    def _check_failure(self, trial: FrozenTrial, failures: int) -> int:
        if trial.state != TrialState.FAIL or trial.user_attrs.get("vpopt_surplus"):
            return 0
        failures += 1
        if failures >= self.config.max_consecutive_failures:
            raise StudyError(
                f"{failures} trials failed in a row; last (trial {trial.number}): "
                f"{trial.user_attrs.get('error', 'unknown error')}")
        return failures

    def _one_trial(self) -> FrozenTrial:
        self._current = None
        try:
            self.study.optimize(self._objective, n_trials=1, catch=(Exception,))
        except KeyboardInterrupt:
            self._requeue_interrupted()
            raise
        return self._frozen(self._current)

    def _frozen(self, number: int | None) -> FrozenTrial:
        if number is None:
            raise StudyError("Optuna did not start a trial")
        return next(t for t in self.study.get_trials(deepcopy=False) if t.number == number)

    def _requeue_interrupted(self) -> None:
        if self._current is None:
            return
        trial = self._frozen(self._current)
        if trial.state == TrialState.RUNNING:
            self.study.tell(trial.number, state=TrialState.FAIL)
        elif trial.state != TrialState.FAIL or trial.user_attrs.get("vpopt_surplus"):
            return
        retry_trial(self.study, trial)

    def _is_surplus(self, trial: optuna.Trial) -> bool:
        live = self.study.get_trials(deepcopy=False,
                                     states=(TrialState.COMPLETE, TrialState.RUNNING))
        earlier = sum(t.number < trial.number for t in live)
        return earlier >= self.config.n_trials

    def _objective(self, trial: optuna.Trial) -> float:
        self._current = trial.number
        trial.set_user_attr("worker", worker_info())
        if self._is_surplus(trial):
            trial.set_user_attr("vpopt_surplus", True)
            raise _Surplus(f"trial {trial.number} exceeds n_trials={self.config.n_trials}")
        vp = suggest_viewpoint(trial, self.config)
        trial.set_user_attr("viewpoint", vp.to_dict())
        trial.set_user_attr("sampler", self.config.sampler.name)
        try:
            records = run_many(self.config.run_spec(), [(vp, s) for s in self.seeds],
                               self.config.n_jobs)
        except Exception as exc:
            trial.set_user_attr("error", f"{type(exc).__name__}: {exc}"[:2000])
            raise
        scores = np.array([r["score"] for r in records], dtype=float)
        trial.set_user_attr("score_sd", float(scores.std(ddof=1)) if len(scores) > 1 else 0.0)
        trial.set_user_attr("runs", records)
        return float(scores.mean())
