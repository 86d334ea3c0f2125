"""A study's report on a scene whose obstacles hide targets has the known-truth section.

Real Optuna studies on the synthetic objective (seconds; it ignores the scene, so the
numbers only check the plumbing: the map's grid read back, the files written), then
``build_report`` without plots; the ray casts are a few seconds. The module's numbers on
hand-made maps: tests/report/test_known_truth.py.
"""

from __future__ import annotations

import json

import pytest
from search_helpers import ROOT, write_study

from vpopt.report.analysis import analyse
from vpopt.report.build import build_report
from vpopt.report.data import load_report
from vpopt.report.plots import view_targets
from vpopt.study.config import load_study
from vpopt.study.run import run_study

#: confirm.delta in reward units: the synthetic objective has no references to scale it
MAP = {"confirm__delta": 0.6, "n_trials": 10}


def _report(tmp_path, **changes):
    run_study(load_study(write_study(tmp_path, **{**MAP, **changes}), {}), progress=False)
    folder = tmp_path / "reports" / "synthetic"
    build_report(folder, renders=False, plots=False)
    return folder


def test_an_occluded_scene_study_reports_the_known_truth(tmp_path):
    folder = _report(tmp_path, scene={"file": str(ROOT / "scenes" / "occluded.toml")})
    best = json.loads((folder / "best.json").read_text())
    truth = json.loads((folder / "known_truth.json").read_text())
    assert truth["grid"]["source"] == "worse_region"
    assert truth["grid"]["radius"] == best["recommendation"]["viewpoint"]["radius"] == 1.6
    # the same cells as the map: its own share comes back from its rectangles
    assert truth["worse_share"] == pytest.approx(best["worse_region"]["share"], abs=1e-6)
    assert 0.05 < truth["hidden_share"] < 0.09
    for key in ("coverage_of_hidden", "false_flag_share_of_clear"):
        assert 0.0 <= truth[key] <= 1.0
    summary = (folder / "summary.md").read_text()
    assert "## Known truth: the hidden region" in summary
    assert "The scene's panel hides near_right and far_right from" in summary
    assert f"and {truth['coverage_of_hidden']:.1%} of the whole hidden region" in summary
    assert "## Known truth" in (folder / "summary.html").read_text().replace("<h2>", "## ")
    data = load_report(folder)
    labels = [label for label, _ in view_targets(data, analyse(data))]
    assert labels[1].startswith("hidden region (near_right, far_right hidden)")


def test_the_paper_scene_study_has_no_known_truth(tmp_path):
    folder = _report(tmp_path)
    assert "worse_region" in json.loads((folder / "best.json").read_text())
    assert not (folder / "known_truth.json").exists()
    assert "Known truth" not in (folder / "summary.md").read_text()
    data = load_report(folder)
    assert not any("hidden region" in label for label, _ in view_targets(data, analyse(data)))
