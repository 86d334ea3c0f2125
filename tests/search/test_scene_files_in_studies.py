"""``scene = "scenes/NAME.toml"`` in study and grid files: the scene and its camera region."""

from __future__ import annotations

import pytest
from search_helpers import ROOT, write_study

from vpopt.experiment.grid_config import from_dict as grid_from_dict
from vpopt.scene.config import SceneConfig
from vpopt.scene.files import load_scene
from vpopt.study.config import load_study

REGION = """
description = "the paper's scene, camera kept to the left half and mid tilts"
[camera_region]
pan = [0.0, 180.0]
tilt = [20.0, 60.0]
[[targets]]
name = "near_right"
[[targets]]
name = "far_left"
"""


def test_a_shipped_scene_by_name_and_by_path(tmp_path):
    by_name = load_study(write_study(tmp_path, scene="occluded"), {})
    by_path = load_study(write_study(tmp_path, scene=str(ROOT / "scenes" / "occluded.toml")),
                         {})
    assert by_name.scene == by_path.scene == load_scene("occluded")
    assert [o.name for o in by_name.scene.obstacles] == ["panel"]
    assert by_name.identity()["scene"] == load_scene("occluded").to_dict()


def test_the_paper_scene_file_keeps_the_default_scene(tmp_path):
    assert load_study(write_study(tmp_path, scene="paper"), {}).scene == SceneConfig()
    grid = grid_from_dict({"scene": "paper"})
    assert grid.scene == SceneConfig() and grid.run_spec().scene == SceneConfig()


def test_the_scene_region_is_the_search_default(tmp_path):
    scene_file = tmp_path / "left.toml"
    scene_file.write_text(REGION)
    config = load_study(write_study(tmp_path, scene=str(scene_file), search__pan=None,
                                    search__tilt=None, search__radius=None), {})
    assert config.search.pan == (0.0, 180.0) and config.search.tilt == (20.0, 60.0)
    narrower = load_study(write_study(tmp_path, scene=str(scene_file), search__tilt=[30, 50],
                                      search__pan=None, search__radius=None), {})
    assert narrower.search.tilt == (30.0, 50.0) and narrower.search.pan == (0.0, 180.0)


def test_a_search_outside_the_scene_region_is_refused(tmp_path):
    scene_file = tmp_path / "left.toml"
    scene_file.write_text(REGION)
    path = write_study(tmp_path, scene=str(scene_file), search__tilt=[10, 85],
                       search__radius=None)
    with pytest.raises(ValueError) as info:
        load_study(path, {})
    assert "search.tilt [10.0, 85.0] is outside the scene's allowed camera region" in str(
        info.value)


def test_a_missing_scene_file_names_it(tmp_path):
    with pytest.raises(ValueError) as info:
        load_study(write_study(tmp_path, scene="scenes/nowhere.toml"), {})
    assert "scenes/nowhere.toml" in str(info.value) and "[scene]" in str(info.value)


@pytest.mark.slow  # two real smoke runs on the Panda (about a minute on 2 cores)
def test_a_real_study_runs_on_the_second_robot(tmp_path):
    import json

    from vpopt.study.run import run_study

    data = {"objective": "vpopt.objective:evaluate", "scene": "panda", "n_trials": 2,
            "seeds_per_trial": 1, "warm_start": False, "search__radius": 1.8,
            "sampler__n_startup_trials": 2, "confirm__n_candidates": 0,
            "budget__preset": "smoke"}
    result = run_study(load_study(write_study(tmp_path, **data), {}), progress=False)
    best = json.loads(result.best_json.read_text())
    assert result.n_complete == 2
    assert best["provenance"]["config"]["scene"]["robot"] == "franka_panda"


STUDY_FILES = sorted((ROOT / "studies").glob("*.toml"))


@pytest.mark.parametrize("path", STUDY_FILES, ids=[p.stem for p in STUDY_FILES])
def test_every_shipped_study_and_grid_file_loads(path):
    """A shipped file that no longer loads would fail only when someone runs it."""
    import os
    import tomllib

    from vpopt.experiment.grid_config import load_grid

    here = os.getcwd()
    os.chdir(ROOT)  # the files name their scenes and runs relative to the repository
    try:
        is_grid = "grid" in tomllib.loads(path.read_text())
        config = load_grid(path) if is_grid else load_study(path, {})
    finally:
        os.chdir(here)
    assert config.name == path.stem
    if "occluded" in path.stem:  # the known-truth studies: a scene that hides targets
        assert any(o.collides for o in config.scene.obstacles)
