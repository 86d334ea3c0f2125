"""Multi-fidelity studies end to end: a synthetic screen rung, then the decision rung.

A small study (8 decision trials, a 64-point screen of ``wrapped_peak_screen``) runs
in process on SQLite in a tmp dir; ``calls`` (the synthetic objectives' calls.log)
proves that a resumed study recomputes neither a finished screen point nor a trial.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from search_helpers import MF_SCREEN, MF_STUDY, calls, snapshot, sqlite_url, write_study

from vpopt.experiment.records import RUN_COLUMNS
from vpopt.objective import synthetic
from vpopt.search.prior import ScreenPrior, fit_scale
from vpopt.search.space import SearchSpace
from vpopt.study import screen as screen_module
from vpopt.study import trials as trials_module
from vpopt.study.config import FidelityConfig, load_study
from vpopt.study.fidelity_checks import screen_minimum
from vpopt.study.run import run_study

SCREEN, MF = MF_SCREEN, MF_STUDY


def _mf_study(tmp_path, **changes):
    return write_study(tmp_path, **{**MF, **changes})


def best_note(result):
    return json.loads(result.best_json.read_text())["worse_region_note"]


def _run(path, **overrides):
    return run_study(load_study(path, overrides), progress=False)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mf")
    path = _mf_study(tmp)
    return tmp, path, _run(path)


def test_study_maps_the_screen_then_searches_and_names_the_rungs(finished):
    tmp, _, result = finished
    assert result.finished and result.n_complete == 8
    table = pd.read_csv(result.report_dir / "screen.csv")
    assert list(table.columns) == screen_module.SCREEN_COLUMNS and len(table) == 64
    assert (table.objective == SCREEN).all() and table.compute_s.ge(0).all()
    assert table.phi.between(10, 85).all() and table.theta.between(0, 360).all()
    runs = pd.read_csv(result.runs_csv)
    assert list(runs.columns) == RUN_COLUMNS
    # no map checks: the synthetic objective has no references, so no δ and no map
    assert runs.stage.value_counts().to_dict() == {"screen": 64, "search": 16, "confirm": 8}
    assert "confirm.delta" in best_note(result)
    assert (runs.stage.iloc[-64:] == "screen").all()  # after the decision rung's rows
    assert (runs[runs.stage != "screen"].objective != SCREEN).all()
    best = json.loads(result.best_json.read_text())
    fid = best["fidelities"]
    assert fid["use"] == "prior-mean" and fid["screen"]["objective"] == SCREEN
    assert fid["screen"]["version"] == "1" and fid["screen"]["points"] == 64
    assert fid["screen"]["runs"] == 64 and fid["screen"]["seconds"] >= 0
    assert fid["decision"]["objective"] == "vpopt.objective.synthetic:wrapped_peak"
    assert fid["decision"]["trials"] == 8 and fid["decision"]["runs"] == 16
    assert fid["prior"]["b"] >= 0 and "a + b s(x)" in fid["prior"]["model"]
    assert best["provenance"]["config"]["fidelities"]["screen_points"] == 64
    assert len(calls(tmp)) == 64 + 16 + fid["decision"]["confirm_runs"]


def test_rerun_recomputes_nothing(finished):
    tmp, path, result = finished
    before = calls(tmp)
    again = _run(path)
    assert calls(tmp) == before and again.n_complete == 8
    assert (json.loads(again.best_json.read_text())["recommendation"]
            == json.loads(result.best_json.read_text())["recommendation"])


def test_interrupted_screen_and_trial_resume_without_recomputing(tmp_path, monkeypatch):
    path = _mf_study(tmp_path, n_trials=6, confirm__n_candidates=0)
    real_screen, real_trial = screen_module.run_many, trials_module.run_many

    def fail_on(n, real):
        count = {"n": 0}

        def run(*args, **kwargs):
            count["n"] += 1
            if count["n"] == n:
                raise KeyboardInterrupt
            return real(*args, **kwargs)
        return run

    monkeypatch.setattr(screen_module, "run_many", fail_on(11, real_screen))
    with pytest.raises(KeyboardInterrupt):
        _run(path)
    done = calls(tmp_path)
    assert len(done) == 10  # ten one-run batches (n_jobs = 1) stored before the kill
    assert len(pd.read_csv(tmp_path / "reports" / "synthetic" / "screen.csv")) == 10
    monkeypatch.setattr(screen_module, "run_many", real_screen)
    monkeypatch.setattr(trials_module, "run_many", fail_on(3, real_trial))
    with pytest.raises(KeyboardInterrupt):
        _run(path)
    assert calls(tmp_path)[:10] == done and len(calls(tmp_path)) == 64 + 2 * 2
    monkeypatch.setattr(trials_module, "run_many", real_trial)
    result = _run(path)
    log = calls(tmp_path)
    assert len(log) == len(set(log)) == 64 + 6 * 2  # nothing computed twice
    assert result.n_complete == 6 and result.best_json.exists()


def _refused(tmp_path, match, **changes):
    path = _mf_study(tmp_path, **changes)
    with pytest.raises(ValueError, match=match):
        _run(path)
    assert not (tmp_path / "reports" / "synthetic" / "study.db").exists()
    assert calls(tmp_path) == []


@pytest.mark.parametrize("screen, why", [
    ("vpopt.objective.synthetic:LANDSCAPES", "is a dict, not an Objective"),
    ("vpopt.objective.synthetic:ScreenField", "is a type, not an Objective"),
    ("vpopt.objective.synthetic:nothing_here", "has no attribute"),
])
def test_a_screen_that_is_not_an_objective_is_refused(tmp_path, screen, why):
    _refused(tmp_path, f"fidelities.screen: .*{why}", fidelities__screen=screen)


def test_a_plain_function_screen_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(synthetic, "plain_screen", lambda vp, seed, budget, runs_dir,
                        scene=None: None, raising=False)
    _refused(tmp_path, "fidelities.screen .* is a plain function",
             fidelities__screen="vpopt.objective.synthetic:plain_screen")


@pytest.mark.parametrize("changes, match", [
    ({"fidelities__decision": None}, "fidelities.decision: a .fidelities. table must name"),
    ({"fidelities__screen": None}, "fidelities.screen: a .fidelities. table must name"),
    ({"fidelities__decision": "vpopt.objective.synthetic:narrow_peak"},
     "fidelities.decision .* differs from the study's objective"),
    ({"fidelities__screen_points": 32}, r"fidelities.screen_points must be >= 43 .*"
                                        "no farther apart than sampler.explore_lengthscale"),
    ({"fidelities__use": "kernel"}, "fidelities.use must be one of prior-mean"),
    ({"sampler__name": "tpe"}, "fidelities.use: 'prior-mean' is the sphere-gp sampler's"),
])
def test_bad_fidelity_tables_are_refused_when_loaded(tmp_path, changes, match):
    path = _mf_study(tmp_path, **changes)
    with pytest.raises(ValueError, match=match):
        load_study(path)


@pytest.mark.parametrize("rung, attribute", [("screen", "wrapped_peak_screen"),
                                             ("decision", "wrapped_peak")])
def test_a_rung_whose_version_changed_is_refused(tmp_path, monkeypatch, rung, attribute):
    path = _mf_study(tmp_path, n_trials=2, confirm__n_candidates=0,
                     sampler__n_startup_trials=2)
    _run(path)
    before, log = snapshot(sqlite_url(tmp_path), "synthetic"), calls(tmp_path)
    monkeypatch.setattr(getattr(synthetic, attribute), "version", "2")
    with pytest.raises(ValueError, match=f"fidelities.{rung}: .* version '1', this "
                                         "file's is .* version '2'"):
        _run(path, n_trials=3)
    assert snapshot(sqlite_url(tmp_path), "synthetic") == before and calls(tmp_path) == log


def test_a_study_without_fidelities_reads_as_before(tmp_path):
    config = load_study(write_study(tmp_path))
    assert config.fidelities == FidelityConfig() and not config.fidelities.enabled
    assert "fidelities" not in config.identity() and "fidelities" not in config.to_dict()
    assert sorted(config.identity()) == ["budget", "objective", "root_seed", "scene",
                                         "search", "seeds_per_trial"]
    mf = load_study(_mf_study(tmp_path / "mf"))
    assert mf.identity()["fidelities"]["screen"] == SCREEN


def test_screen_minimum_and_the_prior_mean_model():
    zone = SearchSpace().zone()
    assert screen_minimum(zone, 15.0) == 76 and screen_minimum(zone, 20.0) == 43
    assert fit_scale([1, 2, 3], [5, 3, 1]) == (3.0, 0.0)  # b >= 0: a flat prior
    a, b = fit_scale([0, 1, 2], [1, 3, 5])
    assert (a, b) == pytest.approx((1.0, 2.0))
    field = synthetic.wrapped_peak_screen.field
    pts = zone.qmc(128, 3)
    prior = ScreenPrior.from_table(zone, pts, [field.score(t, p, 0) for t, p, _ in pts],
                                   lengthscale_deg=15.0)
    x = zone.qmc(12, 5)
    y = 2.0 + 3.0 * field.expected(x[:, 0], x[:, 1])
    model = prior.model(zone).fit(x, y)
    assert model.b > 0 and model.correlation > 0.9
    mean, sd = model.predict(np.array([[350.0, 38.0, 1.8], [150.0, 60.0, 1.8]]))
    assert mean[0] > mean[1] and np.all(sd > 0)
    diff, dsd = model.difference(x[:3], x[0])
    assert diff[0] == pytest.approx(0.0, abs=1e-9) and dsd[0] == pytest.approx(0, abs=1e-4)


def test_the_demo_study_file_names_the_pixel_probe():
    """studies/demo-mf.toml loads, and its screen rung is an Objective (not run here)."""
    from search_helpers import ROOT

    config = load_study(ROOT / "studies" / "demo-mf.toml")
    assert config.fidelities.screen == "vpopt.objective.fidelity:pixel_probe"
    assert screen_module.screen_rung(config).version


def test_the_report_draws_the_screen_and_keeps_it_out_of_the_statistics(finished):
    from vpopt.report.build import build_report

    _, _, result = finished
    out = build_report(result.report_dir, renders=False)
    assert (result.report_dir / "plots" / "screen.png").exists()
    assert any("64 screen run(s)" in note for note in out.analysis.notes)
    views = pd.read_csv(result.report_dir / "viewpoints.csv")
    screen = pd.read_csv(result.report_dir / "screen.csv")
    # no screen-only viewpoint enters the per-viewpoint statistics
    searched = {(round(t, 6), round(p, 6)) for t, p in zip(views.theta, views.phi, strict=True)}
    only_screen = {(round(t % 360, 6), round(p, 6))
                   for t, p in zip(screen.theta, screen.phi, strict=True)} - searched
    assert len(only_screen) >= 60
    assert len(views) <= 16


def test_the_plane_plot_draws_the_studys_own_model(finished):
    """The surface is the prior-mean model the search and the map used, not a plain GP."""
    from vpopt.report.data import load_report
    from vpopt.report.plane import posterior_surface, screen_prior
    from vpopt.search.gp import SphereGP

    _, _, result = finished
    data = load_report(result.report_dir)
    surface = posterior_surface(data, data.runs)
    assert "around the screen prior a + b s(x)" in surface.note
    zone = load_study(result.report_dir.parent.parent / "study.toml", {}).search.zone()
    prior = screen_prior(data, zone)
    assert prior is not None and prior.surface.n_points == 64
    plain = SphereGP(zone, random_state=0).fit(surface.points, surface.values)
    mesh = np.column_stack([surface.theta.ravel(), surface.phi.ravel(),
                            np.full(surface.theta.size, 1.8)])
    inside = np.isfinite(surface.mean.ravel())
    assert not np.allclose(surface.mean.ravel()[inside], plain.predict(mesh)[0][inside],
                           atol=1e-3)


def test_the_report_counts_the_compute_each_run_cost_once_screen_apart(finished):
    """Issue 23's compute count: runs.csv's compute_s, each distinct run once."""
    from vpopt.report.build import build_report
    from vpopt.report.data import load_report

    _, _, result = finished
    build_report(result.report_dir, renders=False, plots=False)
    runs = pd.read_csv(result.runs_csv)
    spent = load_report(result.report_dir).provenance.spent
    distinct = runs.drop_duplicates("cache_key")
    screen = distinct[distinct.stage == "screen"]
    assert spent["screen"] == 64 and spent["screen_s"] == pytest.approx(screen.compute_s.sum())
    assert spent["runs"] == len(distinct) - 64
    assert spent["total_s"] == pytest.approx(distinct.compute_s.sum())
    summary = (result.report_dir / "summary.md").read_text()
    assert "compute time" in summary and "a screen of 64 runs" in summary


def test_the_synthetic_screens_reference_sample_is_the_default_zones_sobol():
    import numpy as np

    from vpopt.objective.synthetic import _reference_sample
    from vpopt.search.space import SearchSpace

    ours = _reference_sample(4096, 12345)
    assert np.array_equal(ours, SearchSpace().zone().qmc(4096, 12345)[:, :2])
