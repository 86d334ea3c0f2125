"""Sphere geometry, the sphere GP, SphereGPSampler and the posterior-mean recommendation."""

from __future__ import annotations

import warnings

import numpy as np
import optuna
import pytest

from vpopt.objective.synthetic import LANDSCAPES
from vpopt.scene.viewpoint import Viewpoint
from vpopt.search.gp import SphereGP, recommend
from vpopt.search.sampler import SphereGPSampler
from vpopt.search.simulate import simulate
from vpopt.search.space import SearchSpace, Zone, angular_distance

optuna.logging.set_verbosity(optuna.logging.WARNING)
ZONE = SearchSpace().zone()


def _botorch_sampler(**kwargs):
    pytest.importorskip("botorch")
    from vpopt.search.botorch_sampler import SphereBoTorchSampler

    return SphereBoTorchSampler(**kwargs)


#: Every sphere sampler passes the same contract tests (determinism, spreading workers,
#: a searched radius and a line pan, a pure function of the trials).
SAMPLER_KINDS = {"sphere-gp": SphereGPSampler, "sphere-botorch": _botorch_sampler}
kinds = pytest.mark.parametrize("kind", list(SAMPLER_KINDS))


def test_qmc_points_cover_the_zone_evenly():
    pts = ZONE.qmc(1024, seed=3)
    assert pts[:, 0].min() >= 0 and pts[:, 0].max() < 360
    assert pts[:, 1].min() >= 10 and pts[:, 1].max() <= 85
    # Area-uniform: sin(tilt) is uniform, so its mean is the midpoint of its range.
    lo, hi = np.sin(np.radians([10, 85]))
    assert np.mean(np.sin(np.radians(pts[:, 1]))) == pytest.approx((lo + hi) / 2, abs=0.01)
    assert np.array_equal(ZONE.qmc(1024, seed=3), pts)
    assert np.array_equal(ZONE.qmc_point(5, seed=3), pts[5])


def test_pan_wraps_in_features_and_clipping():
    f = ZONE.features(np.array([[359.0, 30.0, 1.8], [1.0, 30.0, 1.8], [180.0, 30.0, 1.8]]))
    assert np.linalg.norm(f[0] - f[1]) < 0.05 < np.linalg.norm(f[0] - f[2])
    assert ZONE.clip(np.array([[365.0, 5.0, 1.8]]))[0].tolist() == pytest.approx([5, 10, 1.8])
    line = Zone((-60.0, 60.0), (10.0, 85.0), (1.8, 1.8))
    assert not line.periodic
    assert line.clip(np.array([[90.0, 30.0, 1.8]]))[0, 0] == 60.0
    assert line.to_pan(350.0) == -10.0 and line.to_pan(180.0) is None


def test_perturbations_stay_in_range():
    rng = np.random.default_rng(0)
    zone = Zone((-60.0, 60.0), (20.0, 40.0), (1.2, 2.0))
    pts = zone.perturb(np.array([[59.0, 39.0, 1.9]]), 10.0, 500, rng)
    assert pts[:, 0].max() <= 60 and pts[:, 1].min() >= 20 and pts[:, 1].max() <= 40
    assert pts[:, 2].min() >= 1.2 and pts[:, 2].max() <= 2.0


def test_angular_distance_matches_viewpoint():
    a, b = Viewpoint(350, 38), Viewpoint(0, 30)
    d = angular_distance([[a.theta, a.phi]], [[b.theta, b.phi]])[0]
    assert d == pytest.approx(a.angular_distance(b))


def test_gp_learns_noise_and_wraps():
    rng = np.random.default_rng(1)
    pts = ZONE.qmc(64, seed=1)
    truth = LANDSCAPES["wrapped_peak"].expected(pts[:, 0], pts[:, 1])
    model = SphereGP(ZONE, random_state=0).fit(pts, truth + rng.normal(0, 0.2, len(pts)))
    assert 0.05 < model.noise_sd < 0.5
    mean, sd = model.predict(np.array([[359.9, 38.0, 1.8], [0.1, 38.0, 1.8]]))
    assert mean[0] == pytest.approx(mean[1], abs=0.02) and (sd > 0).all()  # no seam at 0
    believer = model.condition_on(np.array([[100.0, 50.0, 1.8]]))
    assert believer.predict(np.array([[100.0, 50.0, 1.8]]))[1][0] < model.predict(
        np.array([[100.0, 50.0, 1.8]]))[1][0]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sphere_gp_finds_the_wrapped_optimum(seed):
    """Stated target: within 15 degrees of the optimum (pan 350, tilt 38) after 25 trials.

    Each sampler seed comes with its own run-seed list, as a study derives both from its
    root seed. The basin straddles pan = 0/360.
    """
    landscape = LANDSCAPES["wrapped_peak"]
    rec = simulate(landscape, SphereGPSampler(seed=seed, n_candidates=512), 25,
                   seeds=(2 * seed + 1, 2 * seed + 2))[25]
    opt = landscape.optimum
    assert Viewpoint(rec.theta, rec.phi).angular_distance(opt) < 15.0


def _proposals(seed: int, n: int = 12, kind: str = "sphere-gp") -> list[tuple[float, float]]:
    landscape = LANDSCAPES["wrapped_peak"]
    study = optuna.create_study(direction="maximize",
                                sampler=SAMPLER_KINDS[kind](seed=seed, n_startup_trials=4,
                                                            n_candidates=256))
    for _ in range(n):
        t = study.ask()
        theta, phi = t.suggest_float("theta", 0, 360), t.suggest_float("phi", 10, 85)
        study.tell(t, landscape.noisy_score(theta, phi, 1)[0])
    return [(t.params["theta"], t.params["phi"]) for t in study.trials]


@kinds
def test_sampler_is_deterministic_and_seeded(kind):
    assert _proposals(5, kind=kind) == _proposals(5, kind=kind)
    assert _proposals(5, kind=kind) != _proposals(6, kind=kind)


@kinds
def test_sampler_spreads_concurrent_trials(kind):
    """Two trials asked before either is told (two workers) get different points."""
    study = optuna.create_study(direction="maximize",
                                sampler=SAMPLER_KINDS[kind](seed=0, n_startup_trials=3,
                                                            n_candidates=256, explore_every=0))
    for _ in range(6):
        t = study.ask()
        theta, phi = t.suggest_float("theta", 0, 360), t.suggest_float("phi", 10, 85)
        study.tell(t, -abs(theta - 180) / 100 - abs(phi - 40) / 100)
    a, b = study.ask(), study.ask()
    pa = (a.suggest_float("theta", 0, 360), a.suggest_float("phi", 10, 85))
    pb = (b.suggest_float("theta", 0, 360), b.suggest_float("phi", 10, 85))
    assert angular_distance([pa], [pb])[0] > 1.0


@kinds
def test_sampler_respects_a_searched_radius_and_a_line_pan(kind):
    study = optuna.create_study(direction="maximize",
                                sampler=SAMPLER_KINDS[kind](seed=0, n_startup_trials=3,
                                                            n_candidates=128))
    for _ in range(8):
        t = study.ask()
        theta = t.suggest_float("theta", -60, 60)
        phi = t.suggest_float("phi", 20, 40)
        r = t.suggest_float("radius", 1.2, 2.0)
        extra = t.suggest_int("other", 0, 3)  # not a viewpoint: the independent sampler
        study.tell(t, -abs(theta) / 60 - abs(phi - 30) / 10 - abs(r - 1.5) + extra * 0)
    for t in study.trials:
        assert -60 <= t.params["theta"] <= 60 and 20 <= t.params["phi"] <= 40
        assert 1.2 <= t.params["radius"] <= 2.0


def test_recommendation_is_the_posterior_not_the_luckiest_trial():
    """One lucky outlier at the worst place: the optimum is still among the candidates.

    A model that admits 5-10 degree features may believe a lone high trial (it is what a
    narrow peak looks like), so the fluke can be a candidate; the confirm stage, not the
    model, then decides (``test_search_decide.py``). The best trial by posterior mean
    near the optimum is still proposed, and candidates are ``min_separation`` apart.
    """
    rng = np.random.default_rng(0)
    landscape = LANDSCAPES["wrapped_peak"]
    pts = ZONE.qmc(48, seed=2)
    values = landscape.expected(pts[:, 0], pts[:, 1]) + rng.normal(0, 0.05, len(pts))
    far = int(np.argmin(values))
    values[far] = values.max() + 1.0  # a fluke at the worst place
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        best = recommend(ZONE, pts, values, seed=0, n_top=3, min_separation=10.0)
    opt = landscape.optimum
    assert min(Viewpoint(b.theta, b.phi).angular_distance(opt) for b in best) < 15.0
    for a in best:
        for b in best:
            if a is not b:
                assert Viewpoint(a.theta, a.phi).angular_distance(Viewpoint(b.theta, b.phi)) >= 10
    only = recommend(ZONE, pts, values, seed=0, evaluated_only=True)[0]
    assert only.nearest_distance == pytest.approx(0.0, abs=1e-6)


def test_global_step_goes_to_the_empty_cap_and_spreads_workers():
    """A broad hill sampled densely on one side: the global step looks elsewhere.

    Every trial is a global step (explore_every=1). The first proposal after twelve
    trials crowded into pan 0-90 lands far from all of them; a second worker asking
    while the first trial is still running is sent elsewhere again.
    """
    sampler = SphereGPSampler(seed=3, n_startup_trials=1, n_candidates=256, explore_every=1)
    study = optuna.create_study(direction="maximize", sampler=sampler)
    rng = np.random.default_rng(0)
    for theta, phi in zip(rng.uniform(0, 90, 12), rng.uniform(15, 60, 12), strict=True):
        study.enqueue_trial({"theta": float(theta), "phi": float(phi)})
    hill = LANDSCAPES["narrow_peak"]
    for _ in range(12):
        t = study.ask()
        theta, phi = t.suggest_float("theta", 0, 360), t.suggest_float("phi", 10, 85)
        study.tell(t, hill.noisy_score(theta, phi, 1)[0])
    seen = np.array([[t.params["theta"], t.params["phi"]] for t in study.trials])
    a, b = study.ask(), study.ask()
    pa = [a.suggest_float("theta", 0, 360), a.suggest_float("phi", 10, 85)]
    pb = [b.suggest_float("theta", 0, 360), b.suggest_float("phi", 10, 85)]
    assert angular_distance(np.repeat([pa], len(seen), 0), seen).min() > 30.0
    assert angular_distance([pa], [pb])[0] > 30.0
    # A pure function of (seed, trial number, trials): a fresh sampler in the state the
    # second worker saw (the first trial running) proposes the same point.
    again = SphereGPSampler(seed=3, n_startup_trials=1, n_candidates=256, explore_every=1)
    frozen = study._storage.get_trial(b._trial_id)
    redo = again.sample_relative(study, frozen,
                                 again.infer_relative_search_space(study, frozen))
    assert [redo["theta"], redo["phi"]] == pytest.approx(pb)


@kinds
def test_a_proposal_is_a_pure_function_of_the_trials(kind):
    """A fresh sampler asked for trial n in the same state proposes the same point, while
    another trial runs (a global step every 2nd trial, so both steps are covered), and
    leaves the caller's torch random stream alone."""
    import torch

    def make():
        return SAMPLER_KINDS[kind](seed=4, n_startup_trials=3, n_candidates=256,
                                   explore_every=2)

    study = optuna.create_study(direction="maximize", sampler=make())
    hill = LANDSCAPES["twin_peaks"]
    for _ in range(7):
        t = study.ask()
        theta, phi = t.suggest_float("theta", 0, 360), t.suggest_float("phi", 10, 85)
        study.tell(t, hill.noisy_score(theta, phi, 1)[0])
    for _ in range(2):  # trial 7 (local) runs while trial 8 (global) is proposed; then 9
        t = study.ask()
        torch.manual_seed(123)
        expected = torch.rand(1).item()
        torch.manual_seed(123)
        p = [t.suggest_float("theta", 0, 360), t.suggest_float("phi", 10, 85)]
        assert torch.rand(1).item() == expected  # the proposal drew on a forked stream
        again = make()
        frozen = study._storage.get_trial(t._trial_id)
        redo = again.sample_relative(study, frozen, again.infer_relative_search_space(study,
                                                                                    frozen))
        assert [redo["theta"], redo["phi"]] == pytest.approx(p)


def _study_with_a_retry(kind: str, killed_at: int | None, n: int = 9) -> list[tuple]:
    """``n`` complete trials of the wrapped peak; trial ``killed_at`` is failed as a killed
    process leaves it and re-queued by vpopt's recovery, whose retry then completes."""
    from vpopt.search.storage import retry_trial

    study = optuna.create_study(direction="maximize",
                                sampler=SAMPLER_KINDS[kind](seed=3, n_startup_trials=4,
                                                            n_candidates=256))
    hill = LANDSCAPES["wrapped_peak"]
    while len(study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))) < n:
        t = study.ask()
        theta, phi = t.suggest_float("theta", 0, 360), t.suggest_float("phi", 10, 85)
        if t.number == killed_at:
            study.tell(t, state=optuna.trial.TrialState.FAIL)
            retry_trial(study, study._storage.get_trial(t._trial_id))
            continue
        study.tell(t, hill.noisy_score(theta, phi, 1)[0])
    done = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    return [(round(t.params["theta"], 9), round(t.params["phi"], 9)) for t in done]


@kinds
@pytest.mark.parametrize("killed_at", [2, 5])  # a startup (Sobol) trial and a GP trial
def test_a_resumed_study_proposes_what_the_uninterrupted_one_did(kind, killed_at):
    """A trial killed and retried takes a trial number without a proposal; the trials after
    it must still get the uninterrupted study's points (else the run records a killed
    study had already computed for them are left behind)."""
    assert _study_with_a_retry(kind, killed_at) == _study_with_a_retry(kind, None)


def test_botorch_sampler_finds_the_wrapped_optimum():
    """BoTorch's GP on the unit vector wraps pan too: within 15 degrees after 25 trials."""
    landscape = LANDSCAPES["wrapped_peak"]
    rec = simulate(landscape, _botorch_sampler(seed=0, n_candidates=512), 25, seeds=(1, 2))[25]
    assert Viewpoint(rec.theta, rec.phi).angular_distance(landscape.optimum) < 15.0
