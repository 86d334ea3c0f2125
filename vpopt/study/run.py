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
   no trial is still running elsewhere, :func:`finalize`: the deciding stage on the
   complete trials (:func:`vpopt.decision.confirm.conclude`: recommend, confirm, decide,
   map the worse region) with what only the study knows (its luckiest trial, a
   multi-fidelity study's rungs, the provenance), written atomically as ``best.json``.

Every run of it computes where ``[compute]`` says (:mod:`vpopt.experiment.compute`: loky
here, or a Dask cluster, connected before the storage opens so that a wrong scheduler
address fails at once); the storage is only ever opened by this process.

A multi-fidelity study (``[fidelities]``) also checks its screen rung before step 2, its
rungs' versions against the stored ones in step 2, and maps the screen (resumably,
:mod:`vpopt.study.screen`) before step 4; the sampler and the recommendation then use
the screen as the GP's prior mean (:mod:`vpopt.search.prior`).
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import TrialState

from vpopt.atomic import write_json_atomic
from vpopt.decision.confirm import conclude
from vpopt.experiment import compute
from vpopt.experiment.runner import machine_info
from vpopt.masking import scrub
from vpopt.objective.result import package_versions
from vpopt.search.factory import make_sampler
from vpopt.search.storage import (
    StorageHandle,
    complete_trials,
    open_storage,
    recover_dead_trials,
    worker_info,
)
from vpopt.study.config import StudyConfig
from vpopt.study.tables import SEEDS_ATTR, TARGET_ATTR, write_tables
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


def provenance(config: StudyConfig, study: optuna.Study, storage_url: str) -> dict[str, Any]:
    states = [t.state for t in study.get_trials(deepcopy=False)]
    return scrub({  # no password of any URL (file, flags, storage, scheduler) recorded
        "study": config.name, "study_file": config.source_text,
        "study_file_path": config.source_path, "storage": storage_url,
        "config": config.to_dict(), "seeds": study.user_attrs.get(SEEDS_ATTR),
        "budget": config.budget.to_dict(), "sampler": config.sampler.name,
        "n_trials_requested": config.n_trials,
        "n_complete": states.count(TrialState.COMPLETE),
        "n_failed": states.count(TrialState.FAIL), "versions": package_versions(),
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "worker": worker_info(), "machine": machine_info(), "argv": sys.argv,
    })


def finalize(study: optuna.Study, config: StudyConfig, storage_url: str,
             seeds: list[int], *, progress: bool = False, screen: Any = None,
             prior: Any = None) -> dict[str, Any]:
    """Decide, and write ``best.json``; the report as a dict. ``screen`` (the
    :class:`~vpopt.study.screen.ScreenTable`) and ``prior``: a multi-fidelity study's."""
    fitted = complete_trials(study, config.search.zone())
    points, values, trials = fitted
    report = conclude(study, config, fitted, seeds, progress=progress, prior=prior,
                      screen=None if screen is None else screen.points)
    best = max(trials, key=lambda t: t.value)
    report["best_trial"] = {"number": best.number, "value": best.value,
                            "viewpoint": best.user_attrs.get("viewpoint"),
                            "note": "the luckiest trial, for reference; not the answer"}
    if screen is not None and prior is not None:
        from vpopt.study.screen import fidelity_record  # only multi-fidelity studies

        report["fidelities"] = fidelity_record(study, config, screen, prior, points, values,
                                               trials)
    report["provenance"] = provenance(config, study, storage_url)
    write_json_atomic(config.report_dir / "best.json", report)
    return report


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
    if study.user_attrs.get(TARGET_ATTR) != config.n_trials:
        study.set_user_attr(TARGET_ATTR, config.n_trials)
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
