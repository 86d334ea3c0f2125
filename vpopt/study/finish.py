"""The end of a study: the decision on its trials, with the study's provenance, as ``best.json``.

:func:`finalize` reads the complete trials back from the storage
(:func:`vpopt.search.storage.complete_trials`), hands them to the deciding stage
(:func:`vpopt.decision.confirm.conclude`: recommend, confirm, decide and map the worse
region), and adds what only the study knows: its luckiest trial (for reference, never the
answer), a multi-fidelity study's rungs (:func:`vpopt.study.screen.fidelity_record`) and
the provenance of the whole run (the study file, seeds, versions, machine). Everything
goes to ``reports/<study>/best.json``, written atomically.
"""

from __future__ import annotations

import datetime as dt
import sys
from typing import Any

import optuna
from optuna.trial import TrialState

from vpopt.atomic import write_json_atomic
from vpopt.decision.confirm import conclude
from vpopt.experiment.runner import machine_info
from vpopt.masking import scrub
from vpopt.objective.result import package_versions
from vpopt.search.storage import complete_trials, worker_info
from vpopt.study.config import StudyConfig
from vpopt.study.tables import SEEDS_ATTR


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
