"""A scene whose target is anywhere in a region, through the pipeline's real stages."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from vpopt.objective import pipeline
from vpopt.objective.budget import get_budget
from vpopt.objective.data import collect
from vpopt.objective.lockstep import PopulationEvaluator
from vpopt.objective.progress import Bars
from vpopt.objective.references import N_PARAMS, scripted_total
from vpopt.scene.config import SceneConfig
from vpopt.scene.files import load_scene
from vpopt.scene.perception import geometry_cost, project
from vpopt.scene.regions import TargetRegion
from vpopt.scene.task import episode_targets
from vpopt.scene.viewpoint import Viewpoint
from vpopt.worldmodel.probe import probe_pixels_target, probe_target

DISC = TargetRegion("disc", "disc", centre=(0.6, 0.0, 0.07), radius=0.15)


@pytest.fixture(scope="module")
def region_scene():
    return SceneConfig(target_regions=(DISC,), fitness_targets=3, heldout_targets=5)


def test_rollouts_draw_their_targets_from_the_region_the_same_from_every_view(region_scene):
    a = collect(Viewpoint(0, 30), region_scene, 6, np.random.default_rng(1))
    b = collect(Viewpoint(90, 60), region_scene, 6, np.random.default_rng(1))
    assert a["drawn"].all() and (a["corners"] == 0).all()
    assert np.array_equal(a["targets"], b["targets"]) and len(np.unique(a["targets"][:, 0])) == 6
    r = np.linalg.norm(a["targets"][:, :2] - (0.6, 0.0), axis=1)
    assert (r <= 0.15 + 1e-6).all()
    assert not np.array_equal(a["frames"], b["frames"])  # the views differ, the targets not


def test_the_evaluator_runs_drawn_targets_and_the_references_use_the_held_out_ones(
        region_scene):
    sets = episode_targets(region_scene, 0)
    params = np.zeros((2, N_PARAMS))
    with PopulationEvaluator(Viewpoint(0, 30), region_scene, None, None, list(sets.evaluation),
                             2, blind=True) as ev:
        totals = ev.evaluate(params)
    assert totals.shape == (2, 5) and np.allclose(totals[0], totals[1])
    # zero actions: the episode total is 50 frames of the distance from the home tip
    assert np.isclose(totals[0].mean(), scripted_total(region_scene, oracle=False))
    assert scripted_total(region_scene, oracle=True) > totals[0].mean() + 5


def test_the_target_probe_reads_position_off_features_that_hold_it():
    rng = np.random.default_rng(0)
    centres = rng.uniform(-0.2, 0.2, (40, 3))
    z = np.repeat(centres[:, None, :], 5, axis=1) + rng.normal(0, 0.01, (40, 5, 3))
    z = np.concatenate([z, rng.normal(size=(40, 5, 8))], axis=2)
    good = probe_target(z[:30], centres[:30], z[30:], centres[30:])
    assert good["target_r2"] > 0.95 and good["target_rmse"] < 0.03
    noise = rng.normal(size=(40, 5, 11))
    bad = probe_target(noise[:30], centres[:30], noise[30:], centres[30:])
    assert bad["target_r2"] < 0.1 and bad["target_rmse"] > 0.8 * bad["target_sd"]


def test_pixels_show_where_the_target_is_from_a_view_across_it_not_along_it():
    """The known truth of scenes/perception-depth.toml, read off the pixels: along the
    segment every target is drawn at one pixel; across it, at different ones."""
    scene = load_scene("perception-depth")
    along, across = Viewpoint(0, 15), Viewpoint(90, 15)
    held = np.array(episode_targets(scene, 0).evaluation)
    assert project(held, along, scene).std(axis=0).max() < 0.05
    assert project(held, across, scene).std(axis=0).max() > 3.0
    assert geometry_cost(scene, along, held) > 3.0 > 0.1 > geometry_cost(scene, across, held)
    reads = {}
    for name, view in (("along", along), ("across", across)):
        data = collect(view, scene, 24, np.random.default_rng(2))
        reads[name] = probe_pixels_target(data["frames"][:18], data["targets"][:18],
                                          data["frames"][18:], data["targets"][18:],
                                          components=16)["target_r2"]
    assert reads["across"] > reads["along"] + 0.2


def test_the_record_rule_keeps_the_first_vae_and_records_its_miss(tmp_path, region_scene):
    budget = get_budget("smoke", probe_min_accuracy=1.0, vae_attempts=2, vae_miss_rule="record")
    wm = pipeline.world_model(Viewpoint(0, 30), 0, budget, region_scene, tmp_path / "k",
                              Bars(enabled=False), with_mdrnn=False)
    assert [m["attempt"] for m in wm.misses] == [0] and wm.collapses == []
    assert "target_r2" in wm.misses[0] and "corner_accuracy" not in wm.misses[0]
    assert wm.probe["target_r2"] == wm.misses[0]["target_r2"]
    retry = get_budget("smoke", probe_min_accuracy=1.0, vae_attempts=2)
    (tmp_path / "r").mkdir()
    shutil.copy(tmp_path / "k" / "data.npz", tmp_path / "r")  # the same rollouts, not redone
    again = pipeline.world_model(Viewpoint(0, 30), 0, retry, region_scene, tmp_path / "r",
                                 Bars(enabled=False), with_mdrnn=False)
    assert [m["attempt"] for m in again.misses] == [0, 1]
    with pytest.raises(ValueError, match="vae_miss_rule must be one of retry, record"):
        get_budget("smoke", vae_miss_rule="skip")


@pytest.mark.slow
def test_a_region_run_scores_on_held_out_targets_and_resumes_to_the_same_score(
        tmp_path, region_scene):
    from vpopt.objective import evaluate

    result = evaluate(Viewpoint(0, 30), 3, get_budget("smoke"), tmp_path, region_scene)
    assert result.status == "ok" and "target_r2" in result.probe
    assert result.references["oracle"] > result.references["zero"]
    assert result.controller["frames"] == 6 * 4 * 3 * 50 + 3 * 5 * 50
    again = evaluate(Viewpoint(0, 30), 3, get_budget("smoke"), tmp_path, region_scene)
    assert again.cached and again.score == result.score


def test_the_geometry_map_peaks_where_the_truth_says_and_the_cli_refuses_named_targets():
    from vpopt.scene.perception import geometry_map, main

    scene = load_scene("perception-depth")
    held = episode_targets(scene, 0).evaluation[:4]
    cost = geometry_map(scene, [0.0, 90.0], [15.0], held)
    assert cost.shape == (1, 2) and cost[0, 0] > 2.0 > 0.1 > cost[0, 1]
    with pytest.raises(SystemExit, match="no target regions"):
        main(["paper"])
