"""The fidelity ladder: every rung an Objective, the pixel probe's meaning and its screen.

The pixel-probe checks run a small probe (400 frames at 24 px) so the file stays fast;
the world-model rungs' check against the pipeline trains a smoke world model (slow).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from vpopt.objective.base import Objective, RunSpec, resolve_objective
from vpopt.objective.fidelity import LADDER, PixelProbeRung, rung
from vpopt.objective.fidelity_stats import (
    agreement,
    ceiling,
    controllers_per_world_model,
    nested_components,
    nested_ratio_interval,
    noise_cost,
)
from vpopt.objective.pixel_probe import ProbeSettings, pixel_probe_map, simulate_rollouts
from vpopt.scene.config import SceneConfig
from vpopt.scene.files import load_scene
from vpopt.scene.viewpoint import Viewpoint

#: enough to tell a hidden target from a seen one (400 frames at 24 px)
SMALL = ProbeSettings(rollouts=40, stride=5, image_size=24, components=32, features=128,
                      folds=4)
#: enough to check determinism and the screen's bytes (60 frames at 16 px)
TINY = ProbeSettings(rollouts=12, stride=10, image_size=16, components=16, features=32,
                     folds=3)
COMMITTED = Path(__file__).resolve().parents[2] / "reports" / "standard-runs"


@pytest.fixture(scope="module")
def occluded() -> SceneConfig:
    return load_scene("occluded")


def test_every_rung_is_a_declared_objective():
    costs = []
    for short, r in LADDER.items():
        assert isinstance(r, Objective) and r.short == short
        assert r.name == f"vpopt.objective.fidelity:{short}"
        assert resolve_objective(r.name) is r
        assert isinstance(r.version, str) and r.version
        assert isinstance(r.fidelity, str) and r.fidelity
        assert r.expected_cost_s is not None and r.expected_cost_s > 0
        costs.append(r.expected_cost_s)
    assert list(LADDER) == ["pixel_probe", "latent_probe", "reward_model", "standard", "paper"]
    assert costs == sorted(costs), "the ladder is ordered from cheap to dear"
    assert LADDER["pixel_probe"].uses_simulator_state
    assert not LADDER["reward_model"].uses_simulator_state


def test_the_fast_pixel_probe_is_its_own_objective():
    from vpopt.objective.fidelity import pixel_probe, pixel_probe_fast

    assert resolve_objective("vpopt.objective.fidelity:pixel_probe_fast") is pixel_probe_fast
    assert pixel_probe_fast.settings != pixel_probe.settings
    assert pixel_probe_fast.fidelity == "pixel" and pixel_probe.name.endswith(":pixel_probe")
    assert pixel_probe_fast.expected_cost_s < pixel_probe.expected_cost_s


def test_objectives_without_a_rung_keep_their_defaults():
    from vpopt.objective.synthetic import wrapped_peak

    assert wrapped_peak.fidelity == "" and wrapped_peak.expected_cost_s is None


def test_bad_rung_names_list_the_allowed_ones():
    assert rung("pixel_probe") is LADDER["pixel_probe"]
    assert rung("vpopt.objective.fidelity:standard") is LADDER["standard"]
    with pytest.raises(ValueError, match="allowed: pixel_probe, latent_probe, reward_model, "
                                         "standard, paper"):
        rung("pixel")


def test_world_model_rungs_run_at_their_preset():
    from vpopt.objective.budget import get_budget

    standard = LADDER["standard"]
    assert standard.budget_for(RunSpec()).name == "standard"  # RunSpec's default is smoke
    custom = get_budget("standard", generations=70)
    assert standard.budget_for(RunSpec(budget=custom)) is custom
    assert LADDER["paper"].budget_for(RunSpec()).name == "paper"


def test_standard_finds_a_committed_run_instead_of_recomputing():
    from vpopt.objective.pipeline import VERSION
    from vpopt.objective.result import keyed_versions

    assert LADDER["standard"].version == VERSION
    folder = sorted(p for p in COMMITTED.iterdir() if (p / "run.json").exists())[0]
    stored = json.loads((folder / "run.json").read_text().split("\n", 1)[1])
    here = keyed_versions(tuple(stored["packages"]), stored["compute"])
    if here != stored["packages"]:
        pytest.skip("other package versions here: their runs are keyed apart, by design")
    spec = RunSpec(scene=SceneConfig.from_dict(stored["scene"]), runs_dir=str(COMMITTED))
    found = LADDER["standard"].finished(spec, Viewpoint(**stored["viewpoint"]), stored["seed"])
    assert found is not None and found.cached and found.cache_key == folder.name


def _score(rung_: PixelProbeRung, scene: SceneConfig, view: Viewpoint, seed: int,
           runs_dir: Path) -> float:
    return rung_.evaluate(RunSpec(scene=scene, runs_dir=str(runs_dir)), view, seed).score


def test_pixel_probe_is_deterministic_and_differs_between_seeds(tmp_path):
    probe, scene, view = PixelProbeRung(TINY), SceneConfig(), Viewpoint(45, 30)
    first = _score(probe, scene, view, 3, tmp_path / "one")
    simulate_rollouts.cache_clear()
    again = probe.evaluate(RunSpec(scene=scene, runs_dir=str(tmp_path / "two")), view, 3)
    assert again.score == first and not again.cached
    assert probe.evaluate(RunSpec(scene=scene, runs_dir=str(tmp_path / "two")), view,
                          3).cached
    other = _score(probe, scene, view, 4, tmp_path / "one")
    assert other != first
    assert -0.6 < first < 0 and again.normalised_score > 0.1  # better than image-blind


def test_the_batched_map_equals_the_per_view_objective(tmp_path, occluded):
    views = [Viewpoint(90, 15), Viewpoint(270, 15), Viewpoint(0, 45)]
    screen = pixel_probe_map(occluded, views, 7, TINY)
    simulate_rollouts.cache_clear()
    probe = PixelProbeRung(TINY)
    singles = [_score(probe, occluded, v, 7, tmp_path) for v in views]
    assert screen.shape == (3,) and np.array_equal(screen, np.array(singles))


def test_a_screens_views_count_the_shared_simulation_once(tmp_path):
    """compute_s of a screen: the process that simulated the seed's rollouts pays for
    them, the views drawn from the same rollouts after it do not."""
    from vpopt.experiment.records import compute_seconds

    simulate_rollouts.cache_clear()
    probe, spec = PixelProbeRung(TINY), RunSpec(scene=SceneConfig(), runs_dir=str(tmp_path))
    first, second = (probe.evaluate(spec, v, 5) for v in (Viewpoint(0, 30), Viewpoint(90, 45)))
    assert first.timings["simulate_s"] > 0 and second.timings["simulate_s"] == 0.0
    assert second.probe["simulate_s"] == first.probe["simulate_s"]  # kept as information
    assert compute_seconds(second.to_dict()) == pytest.approx(
        second.timings["render_s"] + second.timings["fit_s"])


@pytest.mark.parametrize("seed", [0, 1])
def test_a_view_that_cannot_see_the_targets_probes_worse(seed, occluded):
    """The occluded scene's panel hides both right targets from pan 225-315 at tilt
    10-25; from pan 90 at the same tilt all four are in sight. Hidden, the probe cannot
    tell near_right from far_right (0.3 m apart): its error grows by centimetres."""
    views = [Viewpoint(270, 15), Viewpoint(250, 12), Viewpoint(90, 15), Viewpoint(100, 20)]
    scores = pixel_probe_map(occluded, views, seed, SMALL)
    hidden, clear = scores[:2], scores[2:]
    # measured over seeds 0-7: every hidden view below every clear one, the means
    # 0.04-0.07 m apart
    assert hidden.max() < clear.min() and hidden.mean() < clear.mean() - 0.02, scores


def test_agreement_and_ceiling_behave():
    rng = np.random.default_rng(0)
    truth = {i: float(i) for i in range(12)}
    standard = {i: list(i + rng.normal(0, 0.01, 3)) for i in range(12)}
    a = agreement(truth, standard, n_boot=200)
    assert a["spearman"] == pytest.approx(1.0) and a["p"] < 1e-6
    assert a["ceiling"]["spearman"] > 0.95
    noisy = [list(rng.normal(0, 1, 2)) for _ in range(30)]
    assert ceiling(noisy, sims=200)["pearson"] < 0.7


def test_nested_components_recover_a_known_design():
    rng = np.random.default_rng(1)
    v, w, c = 40, 4, 4
    y = (rng.normal(0, 2.0, (v, 1, 1)) + rng.normal(0, 1.0, (v, w, 1))
         + rng.normal(0, 0.5, (v, w, c)))
    comp = nested_components(y)
    assert comp["var_view"] == pytest.approx(4.0, rel=0.5)
    assert comp["var_world_model"] == pytest.approx(1.0, rel=0.35)
    assert comp["var_controller"] == pytest.approx(0.25, rel=0.2)
    assert sum(comp[k] for k in comp if k.startswith("share_")) == pytest.approx(1.0)
    with pytest.raises(ValueError):
        nested_components(y[:, :1])


def test_nested_ratio_interval_covers_the_truth_at_its_level():
    """Simulated designs of the size run here (6 x 2 x 2): the 95% interval of
    lambda = s2_w / s2_c holds the true 0.5 in about 95% of them."""
    rng = np.random.default_rng(7)
    hits = []
    for _ in range(2000):
        y = (rng.normal(0, 1.0, (6, 1, 1)) + rng.normal(0, np.sqrt(0.5), (6, 2, 1))
             + rng.normal(0, 1.0, (6, 2, 2)))
        r = nested_ratio_interval(y)
        hits.append(r["lambda_low"] <= 0.5 <= r["lambda_high"])
    assert 0.93 < np.mean(hits) < 0.97


def test_nested_ratio_interval_f_matches_scipy_one_way_anova():
    """With each view's mean removed, scipy's one-way ANOVA over the V W world models
    has the same sums of squares; only the between-groups df differ."""
    rng = np.random.default_rng(3)
    y = rng.normal(0, 1, (5, 3, 4)) + rng.normal(0, 1, (5, 3, 1))
    r = nested_ratio_interval(y)
    centred = y - y.mean(axis=(1, 2), keepdims=True)
    f_scipy = stats.f_oneway(*centred.reshape(15, 4)).statistic
    assert r["f"] == pytest.approx(f_scipy * (15 - 1) / (5 * (3 - 1)))
    assert r["df_world_model"] == 10 and r["df_controller"] == 45
    assert r["p_world_model"] == pytest.approx(stats.f.sf(r["f"], 10, 45))
    assert 0 <= r["share_within_world_model_low"] <= r["share_within_world_model_high"] < 1


def test_controllers_per_world_model_finds_the_two_stage_optimum():
    d = controllers_per_world_model(0.25, 200.0, 50.0)
    assert d["ratio"][0] == pytest.approx(1.0)
    assert d["best_k"] == round(np.sqrt(200.0 / (0.25 * 50.0)))  # k* = 4
    assert d["best_ratio"] == pytest.approx((0.25 + 0.25) * 400 / (1.25 * 250))
    assert min(d["ratio"]) >= d["floor"] == pytest.approx(0.2)
    world_only = controllers_per_world_model(50.0, 200.0, 50.0)
    assert world_only["best_k"] == 1  # the noise is the world model's: one controller
    with pytest.raises(ValueError, match="lam"):
        controllers_per_world_model(-1.0, 200.0, 50.0)


@pytest.mark.slow
def test_world_model_rungs_reuse_the_pipeline_stages(tmp_path):
    """At smoke with the reward-model start: the reward-model rung scores the pipeline's
    generation-0 controller exactly, and controller seed 0 of the nested design scores
    what the pipeline scores."""
    from vpopt.objective import world_rungs
    from vpopt.objective.budget import get_budget
    from vpopt.objective.fidelity import LatentProbeRung, RewardModelRung
    from vpopt.objective.pipeline import WORLD_MODEL

    budget = get_budget("smoke", controller_init="reward_model")
    spec, view = RunSpec(budget=budget, runs_dir=str(tmp_path)), Viewpoint(90, 30)
    reward = RewardModelRung(preset=None).evaluate(spec, view, 0)
    latent = LatentProbeRung(preset=None).evaluate(spec, view, 0)
    assert latent.status == "ok" and latent.score > -latent.probe["blind_rmse"]
    full = WORLD_MODEL.evaluate(spec, view, 0)
    assert reward.score == max(full.controller["init"]["totals"])
    cell = world_rungs.nested_run(spec, view, 0, 0, budget)
    assert cell["score"] == full.score
    # the cell keeps what any shorter budget's score is read off: the curve and the start
    assert [tuple(r) for r in cell["curve"]] == [tuple(r) for r in full.curve]
    assert cell["start"] == max(full.controller["init"]["totals"])


def test_noise_cost_pools_the_within_view_variance():
    groups = {"a": [1.0, 3.0], "b": [2.0, 2.0, 5.0], "c": [7.0]}  # c: one run, no df
    out = noise_cost(groups, 10.0)
    pooled = (np.var([1, 3], ddof=0) * 2 + np.var([2, 2, 5], ddof=0) * 3) / 3
    assert out["df"] == 3 and out["s2"] == pytest.approx(pooled)
    assert out["s2_t"] == pytest.approx(10 * pooled)
    with pytest.raises(ValueError, match="two or more runs"):
        noise_cost({"c": [7.0]}, 1.0)


@pytest.mark.slow
def test_a_truncated_curve_scores_what_a_shorter_budget_scores(runs_dir, view, scene):
    """The claim the generations table rests on: stopping CMA-ES at G gives the same
    evaluations as a budget of G generations (same world model, same stream)."""
    from vpopt.objective import evaluate
    from vpopt.objective.budget import get_budget
    from vpopt.objective.fidelity_stats import truncated_score

    common = {"controller_init": "reward_model", "controller_training": "real",
              "eval_every": 2}
    long = evaluate(view, 0, get_budget("smoke", generations=8, **common), runs_dir, scene)
    short = evaluate(view, 0, get_budget("smoke", generations=4, **common), runs_dir, scene)
    assert [tuple(r) for r in short.curve] == [tuple(r) for r in long.curve][:2]
    assert truncated_score(long.curve, 4) == short.score
    start = max(long.controller["init"]["totals"])
    assert truncated_score(long.curve, 0, start) == start
    with pytest.raises(ValueError, match="no evaluation logged by generation 1"):
        truncated_score(long.curve, 1)
