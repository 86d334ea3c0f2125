"""The known truth of a scene whose obstacles hide targets (``vpopt.report.known_truth``).

Ray casts on the worse-region map's default grid (72 x 30 cells over pan 0-360, tilt
10-85), a few seconds for the occluded scene, cached across the module; the worse-region
records are made by hand. A report of a real (synthetic-objective) study on the occluded
scene: tests/search/test_known_truth_study.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.collections import LineCollection

from vpopt.report import known_truth as K
from vpopt.scene.files import load_scene

PAN, TILT = np.linspace(0.0, 360.0, 73), np.linspace(10.0, 85.0, 31)
PC, TC = (PAN[:-1] + PAN[1:]) / 2, (TILT[:-1] + TILT[1:]) / 2
GRID = {"n_pan": 72, "n_tilt": 30, "pan": [0.0, 360.0], "tilt": [10.0, 85.0]}


@pytest.fixture(scope="module")
def occluded():
    return load_scene("occluded")


@pytest.fixture(scope="module")
def truth(occluded):
    return K.known_truth(occluded, PAN, TILT, 1.8)


def cell(pan: float, tilt: float) -> tuple[int, int]:
    """The (tilt, pan) index of the cell holding ``pan``, ``tilt``."""
    return int(np.searchsorted(TILT, tilt) - 1), int(np.searchsorted(PAN, pan) - 1)


def record(mask: np.ndarray) -> dict:
    """A hand-made ``worse_region`` record flagging the cells of ``mask``."""
    return {"level": 0.95, "delta": 1.0, "grid": GRID, "cells": K._rectangles(mask, PAN, TILT)}


def test_the_hidden_region_is_the_panels_cap(truth):
    assert truth.hidden[cell(272.0, 13.0)] and truth.hidden[cell(268.0, 11.0)]
    assert truth.clear[cell(92.0, 13.0)] and not truth.hidden[cell(92.0, 13.0)]
    assert not truth.hidden[TC > 30.0].any()  # nothing above tilt 30
    assert not truth.hidden[:, (PC < 200.0) | (PC > 340.0)].any()  # only on the right
    names = dict(zip(truth.target_names, np.moveaxis(truth.hidden_by, 2, 0), strict=True))
    assert not names["near_left"].any() and not names["far_left"].any()
    assert (names["near_right"] & names["far_right"])[cell(272.0, 13.0)]
    assert not (truth.hidden & truth.clear).any()
    d = truth.to_dict()
    assert 0.06 < d["hidden_share"] < 0.08  # the 7% of scenes/occluded.toml's comment
    theta, phi, hidden = truth.hidden_view()
    assert 260.0 < theta < 280.0 and 10.0 < phi < 20.0
    assert hidden == ("near_right", "far_right")


@pytest.mark.parametrize("which, coverage, false_flag", [
    ("hidden", 1.0, 0.0), ("nothing", 0.0, 0.0), ("everything", 1.0, 1.0)])
def test_coverage_and_false_flags_of_hand_made_maps(occluded, truth, which, coverage,
                                                    false_flag):
    mask = {"hidden": truth.hidden, "nothing": np.zeros_like(truth.hidden),
            "everything": np.ones_like(truth.hidden)}[which]
    got = K.known_truth(occluded, PAN, TILT, 1.8, worse=record(mask))
    assert np.array_equal(got.flagged, mask)  # the rectangles read back as the cells
    d = got.to_dict()
    assert d["coverage_of_hidden"] == coverage and d["false_flag_share_of_clear"] == false_flag
    assert d["meets_targets"] is (which == "hidden")
    assert d["grid"]["source"] == "worse_region"


def test_the_shares_are_area_weighted(occluded, truth):
    """Half the cap (pan < 270) and a clear 20 x 10 degree box: 50.5% and 1.28%."""
    box = np.outer((TC > 30) & (TC < 40), (PC > 80) & (PC < 100))
    mask = (truth.hidden & (PC < 270.0)) | box
    d = K.known_truth(occluded, PAN, TILT, 1.8, worse=record(mask)).to_dict()
    area = np.outer(np.diff(np.sin(np.radians(TILT))), np.full(72, np.radians(5.0)))
    h, c = truth.hidden, truth.clear
    assert d["coverage_of_hidden"] == pytest.approx(area[mask & h].sum() / area[h].sum(),
                                                    abs=1e-6)
    assert d["false_flag_share_of_clear"] == pytest.approx(
        area[mask & c].sum() / area[c].sum(), abs=1e-6)
    assert d["coverage_of_hidden"] == pytest.approx(0.505, abs=0.001)
    assert d["false_flag_share_of_clear"] == pytest.approx(0.0128, abs=0.0001)
    text = " ".join(K.truth_text(K.known_truth(occluded, PAN, TILT, 1.8, worse=record(mask))))
    assert "and 50.5% of the whole hidden region; it flags 1.3% of the views that see " \
           "every target" in text and "not met" in text
    # the core (both right targets hidden) is half covered too: the target is not met
    assert d["coverage_of_target_region"] < 0.8 and d["meets_targets"] is False


def test_the_paper_scene_hides_nothing_and_casts_no_ray(monkeypatch):
    from vpopt.scene.config import SceneConfig

    monkeypatch.setattr(K, "_cast", lambda *a: pytest.fail("a ray cast without obstacles"))
    for scene in (SceneConfig(), load_scene("paper")):
        assert not K.hides_anything(scene)
        assert K.known_truth(scene, PAN, TILT, 1.8, worse=record(np.ones((30, 72), bool))) \
            is None


def test_the_outline_wraps_and_is_drawn_dashed(occluded, truth):
    from matplotlib.figure import Figure

    from vpopt.report.known_truth import draw_outline

    segments = K.outline(truth)
    # the cap's row at tilt 10-12.5 (pan 215-325): its bottom edge lies on the zone's edge
    assert ((215.0, 10.0), (220.0, 10.0)) in segments
    assert all(10.0 <= t <= 30.0 for seg in segments for _, t in seg)
    # the cap moved across pan 0 (305-35 at its widest): no edge at 0 = 360 on this grid
    across = K.KnownTruth(PAN, TILT, 1.8, truth.area, np.roll(truth.hidden_by, 18, axis=1),
                          truth.clear, truth.target_names, ("panel",), None, None)
    assert not [s for s in K.outline(across) if s[0][0] == s[1][0] in (0.0, 360.0)]
    ax = Figure().add_subplot()
    draw_outline(ax, truth, True, "cyan")
    (lines,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert lines.get_label() == "hidden by the scene (ray cast)"
    assert len(lines.get_segments()) == 3 * len(segments)


def test_coverage_by_the_number_of_targets_hidden(occluded, truth):
    """A map of the core (both right targets hidden) covers the core wholly, not the rim."""
    core = truth.hidden_by.sum(axis=2) >= 2
    assert core.any() and (truth.hidden & ~core).any()  # a rim hiding one target exists
    d = K.known_truth(occluded, PAN, TILT, 1.8, worse=record(core)).to_dict()
    by = d["coverage_by_targets_hidden"]
    assert by["2"] == 1.0 and by["1"] == d["coverage_of_hidden"] < 1.0
    text = " ".join(K.truth_text(K.known_truth(occluded, PAN, TILT, 1.8, worse=record(core))))
    assert "covers 100.0% of the region's core (where the obstacles hide the most " \
           "targets at once: near_right and far_right)" in text
    assert d["coverage_of_target_region"] == 1.0 and d["meets_targets"] is True  # no rim
    assert "2 or more 100.0%" in text and f"1 or more {by['1']:.1%}" in text
