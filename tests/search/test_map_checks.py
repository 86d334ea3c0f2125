"""A multi-fidelity study's map checks: decision-rung runs where the screen is lowest.

The checks run after the decision, where the search never went, so the worse-region map
measures the screen's slope there (vpopt.decision.map_checks). Real Optuna studies on the
synthetic screen and objective (seconds); ``calls`` counts what was computed.
"""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pandas as pd
import pytest
from search_helpers import MF_STUDY, calls, write_study

from vpopt.decision import map_checks
from vpopt.search.space import angular_distance
from vpopt.study.config import load_study
from vpopt.study.run import run_study
from vpopt.study.screen import build_prior, load_table, screen_points

#: the small multi-fidelity study with a δ (the synthetic objective has no references)
MF = {**MF_STUDY, "confirm__delta": 0.6}


def _best(path, **overrides):
    result = run_study(load_study(path, overrides), progress=False)
    return result, json.loads(result.best_json.read_text())


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("checks")
    path = write_study(tmp, **MF)
    return tmp, path, *_best(path)


def test_the_checks_go_where_the_screen_is_lowest_and_far_from_the_trials(finished):
    tmp, path, result, best = finished
    checks = best["worse_region"]["checks"]
    assert [c["label"] for c in checks] == ["check-1", "check-2"]
    config = load_study(path, {})
    import optuna

    study = optuna.load_study(study_name=config.name, storage=config.storage_url)
    prior = build_prior(config, load_table(study, config))
    s = prior.surface(screen_points(config))
    trials = pd.read_csv(result.runs_csv).query("stage == 'search'")
    for c in checks:
        vp = [c["viewpoint"][k] for k in ("theta", "phi", "radius")]
        assert c["screen"] <= np.quantile(s, 0.1)  # among the screen's lowest tenth
        far = angular_distance(np.array([vp]), trials[["theta", "phi"]].to_numpy())
        assert far.min() >= 20.0  # sampler.explore_lengthscale from every trial
        assert c["seeds"] == best["provenance"]["seeds"][:2] and len(c["scores"]) == 2
        assert c["mean"] == pytest.approx(np.mean(c["scores"]))
    a, b = (np.array([[c["viewpoint"]["theta"], c["viewpoint"]["phi"]]]) for c in checks)
    assert angular_distance(a, b)[0] >= 20.0
    runs = pd.read_csv(result.runs_csv)
    rows = runs[runs.stage == "check"]
    assert sorted(rows.candidate.unique()) == ["check-1", "check-2"] and len(rows) == 4
    assert best["worse_region"]["n_trials"] == 8  # the checks are not trials
    assert all(e["number"] >= 0 for e in best["worse_region"]["trials_inside"])


def test_the_checks_do_not_change_the_decision(tmp_path, finished):
    *_, best = finished
    path = write_study(tmp_path, **MF, fidelities__map_checks=0)
    _, without = _best(path)
    assert without["recommendation"] == best["recommendation"]
    assert "checks" not in without["worse_region"]
    assert without["worse_region"]["n_trials"] == best["worse_region"]["n_trials"]


def test_a_killed_check_stage_resumes_without_running_a_check_twice(tmp_path, monkeypatch,
                                                                   finished):
    *_, reference = finished
    path = write_study(tmp_path, **MF, n_jobs=1)
    real, batches = map_checks.run_many, {"n": 0}

    def die_after_one(*args, **kwargs):
        if batches["n"] == 1:
            raise KeyboardInterrupt  # as Ctrl-C or SIGTERM would, between check runs
        batches["n"] += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(map_checks, "run_many", die_after_one)
    with pytest.raises(KeyboardInterrupt):
        _best(path)
    monkeypatch.setattr(map_checks, "run_many", real)
    _, best = _best(path)
    assert max(Counter(calls(tmp_path)).values()) == 1  # no run computed twice
    assert best["worse_region"]["checks"] == reference["worse_region"]["checks"]


def test_map_checks_is_not_part_of_the_identity_and_bad_values_are_refused(tmp_path):
    path = write_study(tmp_path, **MF)
    assert "map_checks" not in load_study(path, {}).identity()["fidelities"]
    for bad in (-1, 21):
        with pytest.raises(ValueError, match=r"fidelities.map_checks must be an integer in "
                                             rf"\[0, 20\], got {bad!r}"):
            load_study(write_study(tmp_path, **MF, fidelities__map_checks=bad), {})
    for bad in (1.5, "2"):  # the loader's type check names the field
        with pytest.raises(ValueError, match=rf"map_checks: expected int, got {bad!r}"):
            load_study(write_study(tmp_path, **MF, fidelities__map_checks=bad), {})
