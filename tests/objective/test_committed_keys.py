"""Every committed run keeps its key: the current code finds it without recomputing.

The 119 ``standard`` runs under ``reports/standard-runs`` cost hours. Their keys hash the
objective's declared version (``vpopt.objective.pipeline.VERSION``); if a change to the
scene, the budget or the payload moved any key, these tests fail.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vpopt.objective import RunSpec, evaluate
from vpopt.objective.budget import budget_from_dict
from vpopt.objective.cache import run_key
from vpopt.objective.pipeline import VERSION, run_payload
from vpopt.scene.config import SceneConfig
from vpopt.scene.viewpoint import Viewpoint

REPORTS = Path(__file__).resolve().parents[2] / "reports"
RUNS = REPORTS / "standard-runs"
#: the decision-budget runs of the studies at ``decision`` (issue 31), kept the same way
DECISION_RUNS = REPORTS / "decision-runs"


def _stored(path: Path) -> dict:
    return json.loads(path.read_text().split("\n", 1)[1])  # after the digest line


def _committed(runs: Path = RUNS) -> list[Path]:
    return sorted(p for p in runs.iterdir() if (p / "run.json").exists())


def test_there_are_committed_runs():
    assert len(_committed()) >= 119
    assert len(_committed(DECISION_RUNS)) >= 8  # occluded-decision-mf's search


def test_the_committed_decision_runs_are_todays_decision_budget():
    """A study at ``decision`` resumes them only while the preset computes what they
    did: a redefinition (docs/changelog.md) must move them aside, never re-key them."""
    from vpopt.objective.budget import get_budget

    for folder in _committed(DECISION_RUNS):
        stored = _stored(folder / "run.json")
        assert budget_from_dict(stored["budget"]) == get_budget("decision"), folder.name


@pytest.mark.parametrize("runs", [RUNS, DECISION_RUNS], ids=["standard", "decision"])
def test_the_current_code_computes_every_committed_key(runs):
    for folder in _committed(runs):
        stored = _stored(folder / "run.json")
        assert stored["code"] == VERSION
        view, budget = Viewpoint(**stored["viewpoint"]), budget_from_dict(stored["budget"])
        scene = SceneConfig.from_dict(stored["scene"])
        payload = run_payload(view, stored["seed"], budget, scene, compute=stored["compute"])
        payload["packages"] = stored["packages"]  # the versions of the machine that ran it
        assert payload == stored, folder.name
        assert run_key(payload) == folder.name


@pytest.mark.parametrize("index", [0, 60, -1])
def test_a_committed_run_is_found_not_recomputed(index, tmp_path):
    folder = _committed()[index]
    stored = _stored(folder / "run.json")
    spec = RunSpec(budget=budget_from_dict(stored["budget"]),
                   scene=SceneConfig.from_dict(stored["scene"]), runs_dir=str(RUNS))
    from vpopt.objective.result import keyed_versions

    here = keyed_versions(tuple(stored["packages"]), stored["compute"])
    if here != stored["packages"]:
        pytest.skip("other package versions here: their runs are keyed apart, by design")
    result = evaluate.finished(spec, Viewpoint(**stored["viewpoint"]), stored["seed"])
    assert result is not None and result.cached
    assert result.cache_key == folder.name


def test_the_allowed_camera_region_is_not_part_of_a_run_key():
    import dataclasses

    from vpopt.scene.parts import CameraRegion

    narrow = dataclasses.replace(SceneConfig(), camera_region=CameraRegion(tilt=(20.0, 60.0)))
    assert narrow.to_dict() != SceneConfig().to_dict()  # the study still sees the region
    view = Viewpoint(90.0, 45.0)
    budget = budget_from_dict(_stored(_committed()[0] / "run.json")["budget"])
    assert run_payload(view, 0, budget, narrow) == run_payload(view, 0, budget, SceneConfig())


def test_the_torch_build_label_keys_a_cuda_run_only():
    from vpopt.objective.result import keyed_versions

    names = ("torch", "numpy")
    cpu, cuda = {"device": "cpu", "precision": "fp32"}, {"device": "cuda", "precision": "bf16"}
    for build in ("2.13.0+cpu", "2.13.0+cu130", "2.13.0"):
        versions = {"torch": build, "numpy": "2.3.5"}
        # the committed runs' label, whatever wheel computes on the CPU
        assert keyed_versions(names, cpu, versions) == {"torch": "2.13.0+cpu",
                                                        "numpy": "2.3.5"}
        assert keyed_versions(names, cuda, versions)["torch"] == build
    # a public version still keys apart: 2.14 is other numbers
    assert keyed_versions(names, cpu, {"torch": "2.14.1+cu130"})["torch"] == "2.14.1+cpu"
    assert keyed_versions(names, cpu, {"numpy": "2.3.5"})["torch"] == "?"
