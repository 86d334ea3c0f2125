"""Target regions (``vpopt.scene.regions``): the draws, the sets, the scene's checks."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest
from joblib import Parallel, delayed

from vpopt.scene.config import SceneConfig
from vpopt.scene.env import ReachEnv
from vpopt.scene.files import load_scene, scene_from_dict
from vpopt.scene.parts import Obstacle
from vpopt.scene.regions import TargetRegion, check_disjoint, fitness_set, heldout_set
from vpopt.scene.task import DRAWN, episode_targets
from vpopt.scene.validate import check_regions
from vpopt.scene.viewpoint import Viewpoint

BOX = TargetRegion("box", "box", low=(0.45, -0.2, 0.07), high=(0.7, 0.2, 0.07))
DISC = TargetRegion("disc", "disc", centre=(0.6, 0.0, 0.07), radius=0.15)
SEGMENT = TargetRegion("seg", "segment", start=(0.5, 0.0, 0.2), end=(0.6, 0.1, 0.4))


def _scene(*regions, **fields):
    return SceneConfig(target_regions=regions or (BOX,), **fields)


@pytest.mark.parametrize("region", [BOX, DISC, SEGMENT])
def test_draws_lie_in_their_region_and_repeat_for_one_generator(region):
    a = region.sample(np.random.default_rng(3), 500)
    assert (region.sample(np.random.default_rng(3), 500) == a).all()
    if region.shape == "box":
        assert (a >= np.array(region.low)).all() and (a <= np.array(region.high)).all()
    elif region.shape == "disc":
        r = np.linalg.norm(a[:, :2] - np.array(region.centre[:2]), axis=1)
        assert r.max() <= region.radius and np.allclose(a[:, 2], region.centre[2])
        # uniform by area: half the points within radius / sqrt(2) (binomial sd 0.022)
        assert abs(np.mean(r < region.radius / np.sqrt(2)) - 0.5) < 0.07
    else:
        d = np.subtract(region.end, region.start)
        t = (a - region.start) @ d / (d @ d)
        assert np.allclose(region.start + t[:, None] * d, a) and 0 <= t.min() < t.max() <= 1


def _fitness(seed: int) -> np.ndarray:
    return np.array(episode_targets(_scene(BOX, DISC), seed).fitness)


def test_a_seeds_targets_are_the_same_in_every_process_and_differ_between_seeds():
    here = _fitness(7)
    assert here.shape == (4, 3)
    for n_jobs in (1, 2):
        again = Parallel(n_jobs=n_jobs)(delayed(_fitness)(s) for s in (7, 7, 8))
        assert (again[0] == here).all() and (again[1] == here).all()
        assert not np.isclose(again[2], here).all(axis=1).any()
    code = ("import numpy as np; from vpopt.scene.config import SceneConfig; "
            "from vpopt.scene.task import episode_targets; from tests.scene.test_regions "
            "import BOX, DISC; print(repr(np.array(episode_targets(SceneConfig("
            "target_regions=(BOX, DISC)), 7).fitness).tolist()))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert np.array(eval(out)).tolist() == here.tolist()


def test_the_sets_do_not_depend_on_the_viewpoint_and_the_held_out_set_on_the_seed():
    scene = _scene(BOX, DISC)
    a, b = episode_targets(scene, 1), episode_targets(scene, 2)
    assert not a.shared and np.array_equal(a.evaluation, b.evaluation)
    assert len(a.evaluation) == scene.heldout_targets == 16
    # round-robin: the fitness set alternates box, disc draws
    fit = np.array(a.fitness)
    assert np.allclose(fit[1::2, 2], 0.07) and np.all(np.abs(fit[0::2, 1]) <= 0.2)
    # the draws are independent of any viewpoint: no Viewpoint enters episode_targets
    with ReachEnv(Viewpoint(0, 30), scene) as e1, ReachEnv(Viewpoint(120, 60), scene) as e2:
        for target in a.fitness:
            assert e1.start_episode(target) == DRAWN == e2.start_episode(target)
            assert (e1.target == e2.target).all() and (e1.target == target).all()


def test_named_targets_beside_a_region_join_the_fitness_set_only():
    scene = SceneConfig(target_corners=("near_right",), target_regions=(DISC,))
    sets = episode_targets(scene, 0)
    assert scene.target_names == ("near_right", "disc") and scene.n_targets == 2
    assert len(sets.fitness) == 1 + scene.fitness_targets
    assert np.allclose(sets.fitness[0], (0.35, -0.30, 0.07))
    held = np.array(sets.evaluation)
    assert np.allclose(np.linalg.norm(held[:, :2] - (0.6, 0.0), axis=1) <= 0.15, True)


def test_a_scene_with_no_region_keeps_its_episodes_and_its_key():
    paper = SceneConfig()
    sets = episode_targets(paper, 5)
    assert sets.shared and sets.fitness == (0, 1, 2, 3)
    assert "target_regions" not in paper.to_dict() and "fitness_targets" not in paper.to_dict()
    region = _scene()
    assert region.to_dict()["target_regions"] == [BOX.to_dict()]
    assert region.to_dict()["target_corners"] == []


def test_overlapping_sets_and_bad_counts_are_refused():
    fit = fitness_set(np.empty((0, 3)), (BOX,), 3, 0)
    with pytest.raises(ValueError, match="held-out target 1 .* is also fitness target 2"):
        check_disjoint(fit, np.vstack([heldout_set((BOX,), 1), fit[2:]]))
    check_disjoint(fit, heldout_set((BOX,), 16))
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="fitness_targets must be an integer >= 1"):
            _scene(fitness_targets=bad)
    with pytest.raises(ValueError, match="heldout_targets must be an integer >= 1, got 0"):
        _scene(heldout_targets=0)
    with pytest.raises(ValueError, match="fitness_targets applies to target_regions"):
        SceneConfig(fitness_targets=8)


@pytest.mark.parametrize("fields, message", [
    ({"shape": "sphere"}, "shape must be one of box, disc, segment, got 'sphere'"),
    ({"shape": "box", "low": (0.5, 0, 0.1), "high": (0.5, 0, 0.1)}, "zero size: .*use a target"),
    ({"shape": "disc", "centre": (0.5, 0, 0.1), "radius": 0.0}, "zero size"),
    ({"shape": "segment", "start": (0.5, 0, 0.1), "end": (0.5, 0, 0.1)}, "zero size"),
    ({"shape": "box", "low": (0.6, 0, 0.1), "high": (0.5, 0, 0.1)}, "must be at or below high"),
    ({"shape": "disc", "centre": (0.5, 0, 0.1), "radius": 0.1, "low": (0, 0, 0)},
     "low is not a field of a disc; a disc takes centre and radius"),
    ({"shape": "segment", "start": (0.5, 0), "end": (0.5, 0, 0.1)}, "start must be 3"),
])
def test_a_bad_region_is_refused_naming_the_field(fields, message):
    with pytest.raises(ValueError, match=message):
        TargetRegion("r", **fields)


def test_a_scene_file_reads_regions_and_names_a_bad_entry():
    scene = scene_from_dict({"target": {"fitness_targets": 6}, "target_regions": [
        {"name": "d", "shape": "disc", "centre": [0.6, 0.0, 0.07], "radius": 0.1}]})
    assert scene.target_regions[0].radius == 0.1 and scene.fitness_targets == 6
    with pytest.raises(ValueError, match=r"target_regions\[0\]: missing shape"):
        scene_from_dict({"target_regions": [{"name": "d"}]})
    with pytest.raises(ValueError, match=r"target_regions\[0\].size: unknown field"):
        scene_from_dict({"target_regions": [{"name": "d", "shape": "disc", "size": 1}]})
    with pytest.raises(ValueError, match="names must be unique"):
        SceneConfig(target_regions=(BOX, BOX))


def test_an_unreachable_region_names_its_point_and_the_arms_reach():
    far = TargetRegion("far", "box", low=(0.6, -0.1, 0.07), high=(1.6, 0.1, 0.07))
    with pytest.raises(ValueError, match=r"target_regions\[0\] \(far\): its point \[1\.6, "
                       r"-0\.1, 0\.07\] is out of reach: .* the arm reaches 0\.\d+ m from"):
        check_regions(_scene(far))


def test_a_region_that_sinks_into_the_table_or_an_obstacle_is_refused():
    low = TargetRegion("low", "disc", centre=(0.6, 0.0, 0.03), radius=0.1)
    with pytest.raises(ValueError, match="sinks into the table: its lowest centre is at "
                       "z = 0.03 m, .* needs z >= 0.07"):
        check_regions(_scene(low))
    block = Obstacle("block", "box", (0.6, 0.0, 0.1), (0.1, 0.1, 0.2))
    with pytest.raises(ValueError, match="sinks into obstacle 'block'"):
        check_regions(_scene(DISC, obstacles=(block,)))
    check_regions(_scene(DISC))  # the plain disc passes


def test_a_region_no_view_sees_is_warned_of_by_name():
    wall = Obstacle("wall", "box", (0.6, 0.0, 0.25), (0.9, 0.9, 0.02))  # a lid over it
    hidden = TargetRegion("under", "disc", centre=(0.6, 0.0, 0.1), radius=0.1)
    scene = _scene(hidden, obstacles=(wall,), camera_region={"pan": (0, 360),
                                                             "tilt": (60, 85)})
    with pytest.warns(UserWarning, match="target region 'under': no allowed viewpoint"):
        check_regions(scene)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_regions(_scene(DISC))


def test_the_shipped_perception_scenes_load_and_keep_their_written_truth():
    from vpopt.scene.files import load_truth, scene_path

    for name in ("perception-depth", "perception-height", "perception-grazing"):
        scene, truth = load_scene(name), load_truth(name)
        assert scene.has_regions and scene.heldout_targets == 16
        assert truth.written == "2026-12-25" and truth.effect > 0.5
        text = scene_path(name).read_text()
        assert "THE TRUTH, written before any run" in text
        # the truth is not part of the run key
        without = text.split("[known_truth]")[0] + "[robot]" + text.split("[robot]", 1)[1]
        path = scene_path(name).parent / f".{name}-no-truth.toml"
        try:
            path.write_text(without)
            assert load_scene(path, validate=False).to_dict() == scene.to_dict()
            assert load_truth(path) is None
        finally:
            path.unlink()
    assert load_truth("paper") is None


@pytest.mark.parametrize("table, message", [
    ({"cue": "smell"}, "known_truth: missing better"),
    ({"cue": "smell", "better": [0, 30], "worse": [90, 30], "effect": 1.0,
      "written": "2026-12-25"}, "cue must be one of depth"),
    ({"cue": "depth", "better": [0, 95], "worse": [90, 30], "effect": 1.0,
      "written": "2026-12-25"}, "phi"),
    ({"cue": "depth", "better": [0, 30], "worse": [0, 30], "effect": 1.0,
      "written": "2026-12-25"}, "the same view"),
    ({"cue": "depth", "better": [0, 30], "worse": [90, 30], "effect": 0,
      "written": "2026-12-25"}, "effect must be a number > 0"),
    ({"cue": "depth", "better": [0, 30], "worse": [90, 30], "effect": 1.0,
      "written": "yesterday"}, "written must be a date"),
    ({"cue": "depth", "better": [0, 30], "worse": [90, 30], "effect": 1.0,
      "written": "2026-12-25", "seeds": 3}, "known_truth.seeds: unknown field"),
])
def test_a_bad_known_truth_table_is_refused_naming_the_field(table, message):
    with pytest.raises(ValueError, match=message):
        scene_from_dict({"known_truth": table})
