"""The recorded rule for a failed VAE (``vpopt.objective.vae_attempts``), on real smoke runs.

One smoke epoch leaves the VAE near the mean image (``smoke`` turns the collapse check off
for that reason), so its latents cannot tell the target's four corners apart: a probe
threshold of 1.0 makes every attempt miss, on any CPU.
"""

from __future__ import annotations

import numpy as np
import pytest

from vpopt.objective import pipeline, stages
from vpopt.objective.budget import get_budget
from vpopt.objective.progress import Bars
from vpopt.objective.vae_attempts import train_vae_attempts
from vpopt.worldmodel.checkpoint import load_checkpoint
from vpopt.worldmodel.vae import VAE


def _world(view, scene, budget, run_dir):
    return pipeline.world_model(view, 0, budget, scene, run_dir, Bars(enabled=False),
                                with_mdrnn=False)


def test_with_no_threshold_attempt_zero_is_kept_and_its_checkpoint_has_no_record(
        tmp_path, view, scene):
    wm = _world(view, scene, get_budget("smoke"), tmp_path)
    assert wm.collapses == [] and wm.misses == []
    meta = load_checkpoint(tmp_path / "vae.ckpt", VAE)[1]
    assert "attempts" not in meta  # attempt 0's bytes are what they were before the rule
    assert wm.retries(get_budget("smoke")) == {"vae_collapses": []}


def test_every_attempt_missing_keeps_the_latest_and_records_each_miss(tmp_path, view, scene):
    budget = get_budget("smoke", probe_min_accuracy=1.0, vae_attempts=3)
    wm = _world(view, scene, budget, tmp_path)
    assert [m["attempt"] for m in wm.misses] == [0, 1, 2]
    assert all(m["corner_accuracy"] < 1.0 and m["seconds"] > 0 for m in wm.misses)
    assert wm.vae is not None and wm.probe["corner_accuracy"] == wm.misses[-1]["corner_accuracy"]
    record = stages.vae_attempts_record(tmp_path)
    assert record["attempt"] == 2 and [m["attempt"] for m in record["misses"]] == [0, 1]
    assert wm.retries(budget)["vae_probe_misses"] == wm.misses


def test_a_resumed_run_keeps_the_same_attempt_and_the_whole_record(tmp_path, view, scene):
    budget = get_budget("smoke", probe_min_accuracy=1.0, vae_attempts=2)
    first = _world(view, scene, budget, tmp_path)
    mtime = (tmp_path / "vae.ckpt").stat().st_mtime_ns
    again = _world(view, scene, budget, tmp_path)  # from the stage files: nothing retrains
    assert (tmp_path / "vae.ckpt").stat().st_mtime_ns == mtime
    assert again.misses == first.misses and again.probe == first.probe
    assert (again.latents == first.latents).all()


def test_a_miss_is_retrained_from_the_next_derived_seed(tmp_path, view, scene):
    """Attempt 1 of a run is attempt 1 whatever came before: the rule's seeds are derived,
    so a run killed and resumed retrains the same weights."""
    budget = get_budget("smoke", probe_min_accuracy=1.0, vae_attempts=2)
    a = _world(view, scene, budget, tmp_path / "a")
    b = _world(view, scene, budget, tmp_path / "b")
    assert a.misses[0]["corner_accuracy"] == b.misses[0]["corner_accuracy"]
    assert (a.latents == b.latents).all()
    data = a.data
    # the kept attempt differs from attempt 0's weights: the retry really retrained
    zero = train_vae_attempts(tmp_path / "c", data, a.train_idx, a.held_idx,
                              get_budget("smoke"), pipeline.streams(0)["vae"],
                              Bars(enabled=False))
    assert zero.kept == 0 and not (zero.latents == a.latents).all()


def test_a_run_records_its_misses_and_a_threshold_is_checked(runs_dir, view, scene):
    from vpopt.objective import evaluate

    budget = get_budget("smoke", probe_min_accuracy=1.0, vae_attempts=2)
    r = evaluate(view, 0, budget, runs_dir, scene)
    assert r.status == "ok" and len(r.controller["vae_probe_misses"]) == 2
    for bad in (-0.1, 1.5):
        with pytest.raises(ValueError, match=r"probe_min_accuracy must be in \[0, 1\]"):
            get_budget("smoke", probe_min_accuracy=bad)


def test_a_run_killed_after_a_miss_resumes_to_the_uninterrupted_result(tmp_path, view, scene):
    # attempt 0's checkpoint alone in the run directory is what a kill between a miss and
    # the next attempt leaves (the threshold does not change how a VAE trains)
    _world(view, scene, get_budget("smoke"), tmp_path / "killed")
    budget = get_budget("smoke", probe_min_accuracy=1.0, vae_attempts=2)
    resumed = _world(view, scene, budget, tmp_path / "killed")
    whole = _world(view, scene, budget, tmp_path / "whole")
    assert [m["attempt"] for m in resumed.misses] == [0, 1]
    assert resumed.misses[0]["corner_accuracy"] == whole.misses[0]["corner_accuracy"]
    assert (resumed.latents == whole.latents).all()


def test_the_attempts_limit_is_read_only_when_an_attempt_fails(tmp_path, view, scene):
    """What bench_world_noise.derive_cells assumes: a budget allowing more attempts trains
    the same VAEs as one allowing fewer, up to the fewer's last."""
    def world(name, **fields):
        return _world(view, scene, get_budget("smoke", **fields), tmp_path / name)

    two, three = (world(f"miss{k}", probe_min_accuracy=1.0, vae_attempts=k) for k in (2, 3))
    assert [m["corner_accuracy"] for m in three.misses[:2]] == \
        [m["corner_accuracy"] for m in two.misses]
    assert len(three.misses) == 3 and not (three.latents == two.latents).all()
    six, plain = world("pass6", vae_attempts=6), world("pass3")
    assert six.misses == plain.misses == [] and (six.latents == plain.latents).all()


def _latent_probe(accuracy):
    return {"corner_accuracy": accuracy, "chance": 0.25}


@pytest.mark.parametrize("shows, passes", [(True, False), (False, True)])
def test_a_miss_is_judged_against_what_the_pixels_show(shows, passes, painted):
    """``probe_reference = "pixels"``: 0.5 is a miss where the frames show the corner
    (the pixels read 1.0: 0.5 < 0.6 x 1.0) and not where they hide it (near chance)."""
    from vpopt.objective.vae_attempts import reads_target

    frames, corners = painted(52, 3, shows)
    data, train, held = {"frames": frames, "corners": corners}, np.arange(40), np.arange(40, 52)
    budget = get_budget("decision")
    assert budget.probe_reference == "pixels"
    probe = _latent_probe(0.5)
    assert reads_target(probe, data, train, held, budget) is passes
    assert 0.6 * probe["pixel_corner_accuracy"] > 0.5 if shows else \
        probe["pixel_corner_accuracy"] < 0.5 / 0.6
    memo = {"pixels": 0.3}  # a run's later attempts reuse its frames' reading
    assert reads_target(_latent_probe(0.5), data, train, held, budget, memo)
    absolute = get_budget("decision", probe_reference="none")
    assert reads_target(_latent_probe(0.5), data, train, held, absolute) is False
    # above the threshold the pixel probe never runs: the record keeps its old bytes
    above = _latent_probe(0.6)
    assert reads_target(above, data, train, held, budget) and set(above) == {
        "corner_accuracy", "chance"}


def test_a_real_run_misses_only_below_what_its_frames_show(tmp_path, view, scene):
    budget = get_budget("smoke", probe_min_accuracy=1.0, probe_reference="pixels",
                        vae_attempts=2)
    wm = _world(view, scene, budget, tmp_path)
    assert wm.misses, "one smoke epoch reads the corner below its frames' pixels"
    for miss in wm.misses:
        assert miss["corner_accuracy"] < miss["pixel_corner_accuracy"] <= 1.0
    with pytest.raises(ValueError, match="probe_reference must be one of none, pixels, "
                                         "got 'pixel'"):
        get_budget("smoke", probe_reference="pixel")
