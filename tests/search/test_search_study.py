"""run_study end to end on the synthetic objective (in process, SQLite in a tmp dir)."""

from __future__ import annotations

import json

import optuna
import pandas as pd
import pytest
from search_helpers import calls, snapshot, sqlite_url, write_study

from vpopt import stats
from vpopt.experiment.records import RUN_COLUMNS
from vpopt.search.storage import open_storage
from vpopt.study import trials as trials_module
from vpopt.study.config import load_study
from vpopt.study.run import run_study
from vpopt.study.trials import StudyError


def _run(path, **overrides):
    return run_study(load_study(path, overrides), progress=False)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """One complete 12-trial study with confirmation, shared by the read-only tests."""
    tmp = tmp_path_factory.mktemp("finished")
    path = write_study(tmp)
    return tmp, path, _run(path)


def test_study_completes_and_writes_tables(finished):
    tmp, _, result = finished
    assert result.finished and result.n_complete == 12
    runs = pd.read_csv(result.runs_csv)
    assert list(runs.columns) == RUN_COLUMNS
    search = runs[runs.stage == "search"]
    assert len(search) == 12 * 2
    assert not search.duplicated(["trial", "seed"]).any()
    assert set(search.seed_index) == {0, 1}  # the first two seeds of the shared list
    assert search.worker.str.contains(":").all() and (search.budget == "smoke").all()
    curves = pd.read_csv(result.curves_csv)
    assert set(curves.columns) >= {"theta", "phi", "seed", "generation", "reward"}
    assert len(curves) == len(runs) * 3  # smoke: generations 6 / eval_every 2
    stats.check_runs(runs)  # the statistics layer accepts the table
    assert len(stats.summarize(runs)) >= 12


def test_confirm_stage_shows_a_bar_over_its_new_runs(tmp_path, capsys):
    path = write_study(tmp_path, n_trials=9)
    run_study(load_study(path, {}), progress=True)
    n_confirm = len(calls(tmp_path)) - 9 * 2  # what the search trials did not compute
    err = capsys.readouterr().err
    assert n_confirm > 0
    assert "confirm synthetic: 100%" in err and f"{n_confirm}/{n_confirm}" in err
    capsys.readouterr()
    run_study(load_study(path, {}), progress=True)  # nothing left to run: no confirm bar
    assert "confirm synthetic" not in capsys.readouterr().err


def test_warm_start_runs_the_paper_grid_first(finished):
    tmp, _, result = finished
    trials = snapshot(sqlite_url(tmp), "synthetic")
    first = sorted(tuple(round(v, 6) for _, v in params) for _, _, params, _, _ in trials[:6])
    assert first == sorted([(30.0, 0.0), (30.0, 45.0), (30.0, 90.0),
                            (45.0, 0.0), (45.0, 45.0), (45.0, 90.0)])


def test_best_json_holds_recommendation_confirmation_and_provenance(finished):
    tmp, _, result = finished
    best = json.loads(result.best_json.read_text())
    rec = best["model_argmax"]
    assert rec == best["candidates"][0] and len(best["candidates"]) == 2
    answer = best["recommendation"]  # decided after the confirm stage
    assert answer["verdict"] in ("candidate", "baseline", "tie")
    assert answer["label"] in {c["label"] for c in best["candidates"]} | {"paper-d", "paper-a"}
    assert answer["confirm"]["seeds"] == best["provenance"]["seeds"][:4]
    assert best["as_good_as_best"]["members"] and "familywise" in best["as_good_as_best"][
        "method"]
    conf = rec["confirm"]
    assert len(conf["scores"]) == 4 and conf["seeds"] == best["provenance"]["seeds"][:4]
    assert conf["interval"]["low"] <= conf["interval"]["estimate"] <= conf["interval"]["high"]
    assert conf["comparison"]["test"] == "paired"
    assert conf["comparison"]["b"] == best["baseline"]["label"]
    assert best["baseline"]["paper_point"] in "abcdef"
    prov = best["provenance"]
    assert prov["study_file"] == (tmp / "study.toml").read_text()
    assert prov["budget"]["name"] == "smoke" and prov["n_complete"] == 12
    assert "optuna" in prov["versions"] and prov["sampler"] == "sphere-gp"
    assert "luckiest" in best["best_trial"]["note"]
    runs = pd.read_csv(result.runs_csv)
    confirm = runs[runs.stage == "confirm"]
    assert len(confirm) > 0 and not runs.duplicated(["theta", "phi", "radius", "seed"]).any()


def test_rerun_of_a_finished_study_recomputes_nothing(finished):
    tmp, path, result = finished
    before, first = calls(tmp), json.loads(result.best_json.read_text())
    again = _run(path)
    assert calls(tmp) == before
    assert again.n_complete == 12
    second = json.loads(again.best_json.read_text())
    assert second["recommendation"] == first["recommendation"]


def test_resume_extends_without_recomputing(tmp_path):
    path = write_study(tmp_path, confirm__n_candidates=0, warm_start=False)
    assert _run(path, n_trials=4).n_complete == 4
    done = calls(tmp_path)
    assert len(done) == 8
    result = _run(path, n_trials=7)
    assert result.n_complete == 7
    assert calls(tmp_path)[:8] == done and len(set(calls(tmp_path))) == len(calls(tmp_path))
    runs = pd.read_csv(result.runs_csv)
    assert len(runs) == 14 and sorted(set(runs.trial)) == list(range(7))
    assert result.best_json.exists()  # --confirm 0 still names the recommendation
    rec = json.loads(result.best_json.read_text())["recommendation"]
    assert "confirm" not in rec and rec["verdict"] == "unconfirmed"


def _sequence(tmp_path, n_jobs):
    path = write_study(tmp_path, n_trials=10, n_jobs=n_jobs, confirm__n_candidates=0)
    result = _run(path)
    return [(p, v) for _, _, p, v, _ in snapshot(sqlite_url(tmp_path), "synthetic")], result


def test_same_config_same_viewpoints_and_results(tmp_path):
    a, ra = _sequence(tmp_path / "a", n_jobs=1)
    b, rb = _sequence(tmp_path / "b", n_jobs=1)
    assert a == b
    cols = ["trial", "theta", "phi", "seed", "score"]
    assert pd.read_csv(ra.runs_csv)[cols].equals(pd.read_csv(rb.runs_csv)[cols])


def test_parallel_seeds_give_the_same_results(tmp_path):
    """n_jobs=2 runs seeds in loky workers; the trials and scores do not change."""
    a, _ = _sequence(tmp_path / "a", n_jobs=1)
    b, rb = _sequence(tmp_path / "b", n_jobs=2)
    assert a == b
    assert pd.read_csv(rb.runs_csv).wall_s.notna().all()


def test_changed_identity_is_refused_and_study_untouched(tmp_path):
    path = write_study(tmp_path, n_trials=3, confirm__n_candidates=0)
    _run(path)
    before = snapshot(sqlite_url(tmp_path), "synthetic")
    with pytest.raises(ValueError, match="already exists with different budget"):
        _run(path, budget="quick", n_trials=5)
    changed = write_study(tmp_path, "changed.toml", n_trials=5, search__tilt=[20, 80])
    with pytest.raises(ValueError, match="different search"):
        _run(changed)
    assert snapshot(sqlite_url(tmp_path), "synthetic") == before


def test_sqlite_refuses_a_second_process(tmp_path):
    path = write_study(tmp_path, n_trials=2)
    config = load_study(path)
    config.report_dir.mkdir(parents=True)
    with open_storage(config.storage_url, config.storage), \
            pytest.raises(ValueError, match="in use by pid .* SQLite cannot be shared"):
        run_study(config, progress=False)


def test_failing_objective_stops_after_consecutive_failures(tmp_path):
    path = write_study(tmp_path, objective="vpopt.objective.synthetic:always_fails",
                       max_consecutive_failures=2, warm_start=False)
    with pytest.raises(StudyError, match="2 trials failed in a row.*synthetic failure"):
        _run(path)
    trials = snapshot(sqlite_url(tmp_path), "synthetic")
    assert [state for _, state, _, _, _ in trials] == ["FAIL", "FAIL"]


def test_interrupted_trial_is_retried_first(tmp_path, monkeypatch):
    """Ctrl-C mid-trial: the trial is FAIL, its viewpoint re-queued and run next time."""
    path = write_study(tmp_path, n_trials=5, confirm__n_candidates=0, warm_start=False)
    real, count = trials_module.run_many, {"n": 0}

    def interrupt_third(*args, **kwargs):
        count["n"] += 1
        if count["n"] == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(trials_module, "run_many", interrupt_third)
    with pytest.raises(KeyboardInterrupt):
        _run(path)
    monkeypatch.setattr(trials_module, "run_many", real)
    runs_after_interrupt = pd.read_csv(tmp_path / "reports" / "synthetic" / "runs.csv")
    assert len(runs_after_interrupt) == 4  # two complete trials, written on the way out
    result = _run(path)
    trials = snapshot(sqlite_url(tmp_path), "synthetic")
    states = [s for _, s, _, _, _ in trials]
    assert states.count("COMPLETE") == 5 and states[2] == "FAIL"
    assert trials[3][2] == trials[2][2]  # the retry re-used the interrupted viewpoint
    runs = pd.read_csv(result.runs_csv)
    assert len(runs) == 10 and not runs.duplicated(["trial", "seed"]).any()


def test_grid_sampler_study_recommends_an_evaluated_point(tmp_path):
    path = write_study(tmp_path, n_trials=6, warm_start=False, sampler__name="grid",
                       confirm__n_candidates=1, confirm__baseline="none")
    result = _run(path)
    rec = result.report["model_argmax"]
    assert result.n_complete == 6
    assert rec["nearest_trial_distance_deg"] == pytest.approx(0.0, abs=1e-6)
    assert rec["confirm"]["comparison"] is None
    assert result.report["recommendation"]["verdict"] == "no-baseline"


def test_library_defaults_leave_optuna_usable(tmp_path):
    """run_study returns plain data and leaves Optuna as it found it: its log level and
    the warning filters restored, the study readable by plain Optuna."""
    import warnings

    path = write_study(tmp_path, n_trials=2, confirm__n_candidates=0, warm_start=False,
                       sampler__name="random")
    before = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.DEBUG)
    filters = list(warnings.filters)
    try:
        result = _run(path)
        assert optuna.logging.get_verbosity() == optuna.logging.DEBUG
        assert list(warnings.filters) == filters
    finally:
        optuna.logging.set_verbosity(before)
    assert result.finished and result.storage.startswith("sqlite:///")
    study = optuna.load_study(study_name=result.name, storage=result.storage)
    complete = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    assert len(complete) == 2 and all(t.user_attrs["runs"] for t in complete)


def test_dead_owner_detection():
    """Same host and a dead pid: dead; a live pid, another host or this process: not."""
    import os
    import subprocess
    import sys

    from vpopt.search.storage import _is_dead, worker_info

    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()

    def trial(owner):
        return optuna.trial.create_trial(state=optuna.trial.TrialState.RUNNING,
                                         user_attrs={"worker": owner})

    me = worker_info()
    assert _is_dead(trial({**me, "pid": gone.pid, "id": "x"}), exclusive=False)
    assert not _is_dead(trial({**me, "pid": os.getppid(), "id": "x"}), exclusive=False)
    assert not _is_dead(trial({"host": "elsewhere", "pid": gone.pid}), exclusive=False)
    assert not _is_dead(trial(me), exclusive=False)
    assert _is_dead(trial(me), exclusive=True)  # SQLite lock held: no one else is running


@pytest.mark.parametrize("baseline", ["best-grid", "c"])
def test_tiny_study_still_reports(tmp_path, baseline):
    """Two trials: no model fit, the best trial and the named baseline are confirmed."""
    path = write_study(tmp_path, n_trials=2, warm_start=False, confirm__n_candidates=1,
                       confirm__seeds=2, confirm__baseline=baseline)
    report = _run(path).report
    assert report["baseline"]["paper_point"] == ("a" if baseline == "best-grid" else "c")
    assert report["model_argmax"]["nearest_trial_distance_deg"] == pytest.approx(0, abs=1e-6)
    assert len(report["recommendation"]["confirm"]["scores"]) == 2


def test_compute_s_keeps_a_runs_cost_when_another_study_reads_it_from_the_cache(tmp_path):
    """``runs.csv``'s compute_s is what the run cost when computed, not the cache read."""
    first = pd.read_csv(_run(write_study(tmp_path, confirm__n_candidates=0),
                             n_trials=3).runs_csv)
    assert not first.cached.any() and (first.compute_s > 0).all()
    other = write_study(tmp_path, "other.toml", name="other", confirm__n_candidates=0)
    again = pd.read_csv(_run(other, n_trials=3).runs_csv)
    assert again.cached.all()  # the same seeds and viewpoints: every run from the cache
    cols = ["theta", "phi", "seed"]
    merged = first.merge(again, on=cols, suffixes=("_first", "_again"))
    assert len(merged) == len(first)
    assert (merged.compute_s_first == merged.compute_s_again).all()
