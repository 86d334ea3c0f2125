"""The map of the worse region (``vpopt.decision.worse_region``) and its drawing.

Fast: GP fits on a few dozen synthetic trials, no Optuna study. The truth is
``Landscape.expected`` of ``vpopt.objective.synthetic``.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib import rc_context

from vpopt.decision.worse_region import replicate_noise, worse_region, worse_region_record
from vpopt.objective.synthetic import LANDSCAPES, Landscape
from vpopt.search.gp import SphereGP
from vpopt.search.space import SearchSpace, Zone, angular_distance

ROOT = Path(__file__).resolve().parents[2]
ZONE = SearchSpace().zone()
SEEDS = (5, 6)


def trials(landscape: Landscape, n: int = 48, qmc_seed: int = 1):
    """``n`` area-uniform trials, their 2-seed mean values and per-seed scores."""
    pts = ZONE.qmc(n, qmc_seed)
    scores = [[landscape.noisy_score(t, p, s)[0] for s in SEEDS] for t, p, _ in pts]
    return pts, np.mean(scores, axis=1), scores


def centres(region):
    pan, tilt = region.pan_edges, region.tilt_edges
    return np.meshgrid((pan[:-1] + pan[1:]) / 2, (tilt[:-1] + tilt[1:]) / 2)


def test_difference_is_the_joint_latent_posterior():
    pts, vals, _ = trials(LANDSCAPES["narrow_peak"], 24)
    model = SphereGP(ZONE, random_state=0).fit(pts, vals, 0.05)
    query, ref = ZONE.qmc(16, 9), np.array([200.0, 40.0, 1.8])
    mean, sd = model.difference(query, ref)
    x = ZONE.features(np.vstack([query, ref]))
    mu, cov = model._gp.predict(x, return_cov=True)  # noise on the diagonal only
    cov -= model.noise_variance * np.eye(len(x))
    want = np.diag(cov)[:-1] + cov[-1, -1] - 2 * cov[:-1, -1]
    assert np.allclose(mean, model._scale * (mu[:-1] - mu[-1]))
    assert np.allclose(sd, model._scale * np.sqrt(want))


def test_default_fit_is_the_search_fit():
    pts, vals, _ = trials(LANDSCAPES["wrapped_peak"], 16)
    plain = SphereGP(ZONE, random_state=3).fit(pts, vals)
    assert plain._gp.alpha == 1e-8 and plain.noise_floor is None
    floored = SphereGP(ZONE, random_state=3).fit(pts, vals, np.full(16, 0.2))
    assert np.allclose(floored._gp.alpha, 0.2 / floored._scale**2 + 1e-8)
    believer = floored.condition_on(ZONE.qmc(2, 4))  # trials keep their noise
    assert len(believer._gp.alpha) == 18 and believer._gp.alpha[-1] == 1e-8


def test_replicate_noise_removes_the_shared_seed_effect():
    rng = np.random.default_rng(0)
    y = rng.normal(0, 1, (40, 1)) + np.array([[0.0, 3.0]]) + rng.normal(0, 0.5, (40, 2))
    two_way, pooled = replicate_noise(y), replicate_noise(y, shared_seeds=False)
    assert two_way.method == "two-way" and pooled.method == "pooled"
    assert 0.35 < two_way.run_sd < 0.65 < 1.5 < pooled.run_sd  # the 3.0 seed offset is gone
    assert np.allclose(two_way.variance, two_way.run_sd**2 / 2)
    assert replicate_noise([[1.0, 2.0], [3.0], [0.0, 0.0, 3.0]]).method == "pooled"


def test_flagged_region_lies_inside_the_truly_worse_region():
    land = LANDSCAPES["wrapped_peak"]
    pts, vals, scores = trials(land)
    noise = replicate_noise(scores)
    rec, delta = np.array([350.0, 38.0, 1.8]), 0.5
    region = worse_region(ZONE, pts, vals, rec, delta, noise_variance=np.array(noise.variance))
    true = land.expected(*centres(region))
    worse = true < float(land.expected(rec[0], rec[1])) - 0.9 * delta  # score slope ~0.95
    a = region.area
    assert region.share > 0.3
    assert a[region.flagged & ~worse].sum() <= 0.05 * a[region.flagged].sum()
    assert a[region.flagged & worse].sum() >= 0.3 * a[worse].sum()
    tt, pp = centres(region)
    near = angular_distance(np.column_stack([tt.ravel(), pp.ravel()]), rec[None, :2])
    assert not region.flagged.ravel()[near < 8].any()  # the peak itself is not worse
    assert region.probability.max() <= 1 and region.probability.min() >= 0


def test_flat_landscape_flags_nothing():
    pts, vals, scores = trials(Landscape("flat", ()), 40)
    region = worse_region(ZONE, pts, vals, [90.0, 30.0], 0.25,
                          noise_variance=np.array(replicate_noise(scores).variance))
    assert region.share < 0.01 and len(region.trials_inside) <= 1


def test_pan_wrap_region_straddling_zero():
    dip = Landscape("dip", ((0.0, 40.0, 15.0, -1.0),))
    pts = ZONE.qmc(64, 2)
    vals = dip.expected(pts[:, 0], pts[:, 1])
    shares = []
    for pan in ((0.0, 360.0), (-180.0, 180.0)):
        zone = Zone(pan, ZONE.tilt, ZONE.radius)
        p = zone.clip(pts)
        region = worse_region(zone, p, vals, [180.0, 40.0], 0.5, noise_variance=1e-3)
        tt, pp = centres(region)
        tt = tt % 360
        near = (np.abs(pp - 40) < 2) & ((tt < 5) | (tt > 355))
        assert region.flagged[near].all()  # both sides of the seam
        assert not region.flagged[(np.abs(tt - 180) < 30)].any()
        shares.append(region.share)
    assert shares[0] > 0.02 and abs(shares[0] - shares[1]) < 0.01


@pytest.mark.parametrize("change, name", [
    ({"delta": 0.0}, "delta"), ({"delta": -1.0}, "delta"), ({"delta": float("nan")}, "delta"),
    ({"delta": "1"}, "delta"), ({"level": 0.0}, "level"), ({"level": 1.0}, "level"),
    ({"level": 1.5}, "level"), ({"level": float("nan")}, "level"),
    ({"values": [1.0, float("nan"), 2.0, 3.0]}, "values"),
    ({"points": [[0, 30, 1.8], [10, float("nan"), 1.8], [20, 30, 1.8], [30, 30, 1.8]]},
     "points"),
    ({"recommendation": [10.0, 89.0]}, "recommendation"),
    ({"noise_variance": -1.0}, "noise_variance"), ({"n_grid": (0, 3)}, "n_grid"),
])
def test_bad_input_is_a_one_line_value_error(change, name):
    args = {"points": [[0, 30, 1.8], [90, 30, 1.8], [180, 30, 1.8], [270, 30, 1.8]],
            "values": [1.0, 2.0, 3.0, 4.0], "recommendation": [90.0, 30.0], "delta": 0.5,
            "level": 0.95} | change
    with pytest.raises(ValueError) as exc:
        worse_region(ZONE, **args)
    text = str(exc.value)
    assert "\n" not in text and text.startswith(name)
    if name in ("delta", "level"):
        assert repr(change[name]) in text


def test_record_is_json_clean():
    pts, vals, scores = trials(LANDSCAPES["twin_peaks"], 32)
    rec = worse_region_record(ZONE, pts, vals, [100.0, 25.0, 1.8], 0.5, 0,
                              seed_scores=scores, trial_numbers=list(range(10, 42)))
    text = json.dumps(rec, allow_nan=False)
    assert json.loads(text) == rec
    assert rec["noise"]["model"] == "measured" and rec["noise"]["estimate"]["df"] == 31
    assert all(isinstance(t["number"], int) and t["number"] >= 10
               for t in rec["trials_inside"])
    assert 0 < rec["share"] < 1 and all(len(c) == 4 for c in rec["cells"])
    learned = worse_region_record(ZONE, pts, vals, [100.0, 25.0], 0.5)
    assert learned["noise"]["model"] == "learned" and "estimate" not in learned["noise"]


# --- the report ---------------------------------------------------------------------


def _plane_svg(data) -> bytes:
    from vpopt.report import plots
    from vpopt.report.analysis import Analysis
    from vpopt.report.best_set import best_set
    from vpopt.report.data import analysis_runs
    from vpopt.report.plane import posterior_surface, recommendation
    from vpopt.stats.choices import StatsSpec

    runs, _ = analysis_runs(data.runs)
    empty = pd.DataFrame()
    a = Analysis(runs, empty, empty, empty, empty, empty, StatsSpec(),
                 best_set=best_set(data, runs, empty, 0.05))
    fig = plots.plane_figure(a, data.provenance, posterior_surface(data, runs),
                             recommendation(data))
    buf = io.BytesIO()
    with rc_context({"svg.hashsalt": "vpopt-report"}):
        fig.savefig(buf, format="svg", dpi=120, metadata={"Date": None})
    return buf.getvalue()


def test_plane_plot_without_a_worse_region_is_unchanged(monkeypatch):
    from vpopt.report import plots
    from vpopt.report.data import load_report

    folder = ROOT / "reports" / "sphere-standard"
    data = load_report(folder)
    committed = (folder / "plots" / "plane.svg").read_bytes()
    assert "worse_region" in data.best and _plane_svg(data) == committed
    data.best.pop("worse_region")  # a best.json from before the map: drawn without it
    calls = []
    monkeypatch.setattr(plots, "_worse_region", lambda *a: calls.append(a))
    without = _plane_svg(data)
    assert calls == [] and without != committed
    data.best["worse_region"] = {"level": 0.95, "delta": 0.5, "share": 0.01, "cells": [
        [357.5, 362.5, 30.0, 32.5]], "trials_inside": []}
    _plane_svg(data)
    assert len(calls) == 2  # both panels


def test_worse_region_drawing_wraps_and_reports_text():
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    from vpopt.report import plots
    from vpopt.report.plane import worse_region_text

    record = {"level": 0.95, "delta": 0.5, "share": 0.123, "cells": [
        [357.5, 362.5, 30.0, 32.5], [10.0, 20.0, 40.0, 42.5]],
        "trials_inside": [{"number": 3, "theta": 12.0, "phi": 41.0, "probability": 0.99}],
        "noise": {"model": "measured", "trial_sd": 1.27}}
    ax = Figure().add_subplot()
    plots._worse_region(ax, record, False, "white")
    boxes = [p for p in ax.patches if isinstance(p, Rectangle)]
    assert sorted(round(p.get_x(), 1) for p in boxes) == [-2.5, 10.0, 357.5]
    text = worse_region_text(record)
    assert text.startswith("12.3% of the searched zone is worse than the recommendation by "
                           "more than 0.5 with posterior probability >= 0.95; 1 trial lies")
    assert "measured" in text


def _screen_prior(land: Landscape, n: int = 256):
    from vpopt.objective.synthetic import ScreenField
    from vpopt.search.prior import ScreenPrior

    field = ScreenField(land)
    pts = ZONE.qmc(n, 11)
    scores = np.array([field.score(t, p, 0) for t, p, _ in pts])
    return ScreenPrior.from_table(ZONE, pts, scores, random_state=0, lengthscale_deg=15.0)


def test_a_screen_prior_maps_more_of_the_worse_region_from_few_trials_and_stays_honest():
    """A multi-fidelity study's map: the screen's a + b s(x) carries the shape, so 12
    trials flag far more of the truly worse area than the plain GP does from them."""
    land = LANDSCAPES["wrapped_peak"]
    pts, vals, scores = trials(land, 12)
    noise = np.array(replicate_noise(scores).variance)
    rec, delta = np.array([350.0, 38.0, 1.8]), 0.5
    plain = worse_region(ZONE, pts, vals, rec, delta, noise_variance=noise)
    mf = worse_region(ZONE, pts, vals, rec, delta, noise_variance=noise,
                      prior=_screen_prior(land))
    worse = land.expected(*centres(mf)) < float(land.expected(rec[0], rec[1])) - 0.9 * delta
    a = mf.area
    covered = a[mf.flagged & worse].sum() / a[worse].sum()  # measured: 0.79 against 0.0
    assert covered >= 0.5 and covered >= a[plain.flagged & worse].sum() / a[worse].sum() + 0.4
    assert a[mf.flagged & ~worse].sum() <= 0.05 * a[mf.flagged].sum()
    record = worse_region_record(ZONE, pts, vals, rec, delta, seed_scores=scores,
                                 prior=_screen_prior(land))
    assert "screen's prior mean" in record["method"]


def test_the_screen_slopes_standard_error_widens_the_difference():
    from vpopt.search.prior import slope_se

    land = LANDSCAPES["wrapped_peak"]
    pts, vals, _ = trials(land, 12)
    model = _screen_prior(land).model(ZONE, random_state=0).fit(pts, vals, 0.05)
    assert 0 < model.b_se < np.inf and model.record()["b_se"] == model.b_se
    query, ref = ZONE.qmc(32, 5), np.array([350.0, 38.0, 1.8])
    _, sd = model.difference(query, ref)
    _, residual_sd = model.residual.difference(query, ref)
    gap = model.surface(query) - model.surface(ref[None, :])[0]
    assert np.allclose(sd, np.sqrt(residual_sd**2 + (model.b_se * gap) ** 2))
    assert slope_se([1.0, 2.0], [1.0, 2.0], 0.0, 1.0) == np.inf  # two trials: no error
    s = np.array([0.0, 1.0, 2.0, 3.0])
    y = 1.0 + 2.0 * s + np.array([0.1, -0.1, -0.1, 0.1])
    import scipy.stats

    fit = scipy.stats.linregress(s, y)
    assert slope_se(s, y, fit.intercept, fit.slope) == pytest.approx(fit.stderr)
