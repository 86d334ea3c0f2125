"""``run_study(config) -> StudyResult``: what ``vpopt study`` does.

Order of work, so that a bad input never touches an existing study:

1. resolve the objective and build the sampler (``ValueError`` on a bad name);
2. open the storage (SQLite: take the lock, refuse if held) and create or load the
   study; a loaded study must have the same identity (objective, search space, budget,
   scene, seeds; see ``StudyConfig.identity``), else ``ValueError`` naming the keys;
3. record the seed list in the study's user attributes, fail and re-queue trials left
   RUNNING by dead processes, enqueue the paper's six viewpoints if asked
   (``skip_if_exists=True``);
4. run trials until the study holds ``n_trials`` COMPLETE ones (old ones count, so
   re-running the same command resumes; see :mod:`vpopt.study.trials`);
5. regenerate ``runs.csv``/``curves.csv`` from the storage (also after Ctrl-C), and, when
   no trial is still running elsewhere, recommend, confirm and write ``best.json``.

Every run of it computes where ``[compute]`` says (:mod:`vpopt.experiment.compute`: loky
here, or a Dask cluster, connected before the storage opens so that a wrong scheduler
address fails at once); the storage is only ever opened by this process.

A multi-fidelity study (``[fidelities]``) also checks its screen rung before step 2, its
rungs' versions against the stored ones in step 2, and maps the screen (resumably,
:mod:`vpopt.study.screen`) before step 4; the sampler and the recommendation then use
the screen as the GP's prior mean (:mod:`vpopt.search.prior`).
"""

from __future__ import annotations

import json
import logging
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import TrialState

from vpopt.experiment import compute
from vpopt.search.factory import make_sampler
from vpopt.search.storage import StorageHandle, open_storage, recover_dead_trials
from vpopt.study.config import StudyConfig
from vpopt.study.finish import finalize
from vpopt.study.tables import SEEDS_ATTR, write_tables
from vpopt.study.trials import TrialLoop

IDENTITY_ATTR = "vpopt_identity"
log = logging.getLogger("vpopt.search")


@dataclass
class StudyResult:
    """What a call of :func:`run_study` achieved (``report`` is best.json's content)."""

    name: str
    storage: str
    n_complete: int
    n_trials: int
    finished: bool
    report_dir: Path
    runs_csv: Path
    curves_csv: Path
    best_json: Path | None = None
    report: dict[str, Any] | None = None
    recovered: list[int] = field(default_factory=list)
    note: str = ""


def _open_study(config: StudyConfig, handle: StorageHandle,
                sampler: optuna.samplers.BaseSampler) -> tuple[optuna.Study, bool]:
    """Create the study, or load it; True if this process created it."""
    try:
        study = optuna.create_study(storage=handle.storage, sampler=sampler,
                                    study_name=config.name, direction="maximize")
        return study, True
    except optuna.exceptions.DuplicatedStudyError:
        return optuna.load_study(study_name=config.name, storage=handle.storage,
                                 sampler=sampler), False


def _check_identity(study: optuna.Study, config: StudyConfig) -> None:
    want = json.loads(json.dumps(config.identity()))
    # Trials first: the creator stores the identity before any trial exists, so a study
    # with trials but no identity was not made by vpopt (not a race with its creator).
    has_trials = bool(study.get_trials(deepcopy=False))
    have = study.user_attrs.get(IDENTITY_ATTR)
    if have is None:
        if has_trials:
            raise ValueError(f"study {config.name!r} exists in the storage but was not made "
                             "by vpopt study; choose another name")
        study.set_user_attr(IDENTITY_ATTR, want)
        return
    diff = sorted(k for k in set(want) | set(have) if want.get(k) != have.get(k))
    if diff:
        detail = "; ".join(f"{k}: stored {have.get(k)!r}, file {want.get(k)!r}" for k in diff)
        raise ValueError(
            f"study {config.name!r} already exists with different {', '.join(diff)} "
            f"({detail}); its trials would not be comparable. Use another name, or "
            "restore the original settings to resume it")


def _seed_list(study: optuna.Study, config: StudyConfig) -> list[int]:
    seeds = config.seed_list()
    stored = study.user_attrs.get(SEEDS_ATTR)
    if stored is not None and stored[:len(seeds)] != seeds[:len(stored)]:
        raise ValueError(f"study {config.name!r}: stored seed list {stored[:4]}... differs "
                         f"from this file's {seeds[:4]}...")
    if stored is None or len(stored) < len(seeds):
        study.set_user_attr(SEEDS_ATTR, seeds)
        return seeds
    return list(stored)


def _warm_start(study: optuna.Study, config: StudyConfig, created: bool, exclusive: bool
                ) -> None:
    # Only the creator (or the lone SQLite owner) enqueues: two workers joining a new
    # server study at once would otherwise both pass skip_if_exists and queue twice.
    if not config.warm_start or not (created or exclusive) or config.sampler.name == "grid":
        return  # (the grid sampler runs the paper's points itself)
    for label, vp in config.search.paper_points():
        params = config.search.params(vp)
        if params is None:
            log.warning("warm start: paper viewpoint %s (%s) is outside the search space",
                        label, vp.label())
            continue
        study.enqueue_trial(params, user_attrs={"warm_start": f"paper-{label}"},
                            skip_if_exists=True)


def _counts(study: optuna.Study) -> dict[TrialState, int]:
    out = dict.fromkeys(TrialState, 0)
    for t in study.get_trials(deepcopy=False):
        out[t.state] += 1
    return out


def run_study(config: StudyConfig, *, progress: bool = True) -> StudyResult:
    """Run (or resume, or join) the study of ``config``; see the module docstring."""
    config.run_spec().resolve()  # a bad objective fails before any work
    if config.fidelities.enabled:
        from vpopt.study.screen import screen_rung

        screen_rung(config)  # so does a screen rung that is not an Objective
    sampler = make_sampler(config.sampler, config.search, config.sampler_seed())
    config.report_dir.mkdir(parents=True, exist_ok=True)
    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # no per-trial INFO under the bar
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            with compute.session(config.compute), \
                    open_storage(config.storage_url, config.storage) as handle:
                return _run(config, handle, sampler, progress)
    finally:
        optuna.logging.set_verbosity(verbosity)


def _run(config: StudyConfig, handle: StorageHandle, sampler: optuna.samplers.BaseSampler,
         progress: bool) -> StudyResult:
    study, created = _open_study(config, handle, sampler)
    _check_identity(study, config)
    screen = prior = None
    if config.fidelities.enabled:
        from vpopt.study import screen as screen_stage

        screen_stage.check_versions(study, config)
    seeds = _seed_list(study, config)
    recovered = recover_dead_trials(study, handle.exclusive)
    _warm_start(study, config, created, handle.exclusive)
    loop = TrialLoop(study, config, seeds[:config.seeds_per_trial], progress=progress,
                     storage=handle.storage)
    try:
        if config.fidelities.enabled:
            screen = screen_stage.run_screen(study, config, progress=progress)
            prior = screen_stage.build_prior(config, screen)
            sampler.set_prior(prior)  # type: ignore[attr-defined]  # sphere-gp: checked
        finished = loop.run()
    finally:
        runs_csv, curves_csv = write_tables(study, config.report_dir)
    counts = _counts(study)
    result = StudyResult(
        name=config.name, storage=handle.masked_url, n_complete=counts[TrialState.COMPLETE],
        n_trials=config.n_trials, finished=finished, report_dir=config.report_dir,
        runs_csv=runs_csv, curves_csv=curves_csv, recovered=recovered, note=loop.note)
    if finished and counts[TrialState.RUNNING] == 0:
        result.report = finalize(study, config, handle.masked_url, seeds, progress=progress,
                                 screen=screen, prior=prior)
        result.best_json = config.report_dir / "best.json"
        write_tables(study, config.report_dir)  # now with the confirm runs
    elif finished:
        result.note = (f"{counts[TrialState.RUNNING]} trial(s) still running in other "
                       "workers; the last one to finish writes best.json")
    return result
