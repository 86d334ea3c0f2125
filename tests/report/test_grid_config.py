"""The grid file: validation, defaults, flags and the shared seed list."""

from __future__ import annotations

import json

import pytest
from report_helpers import REPO, write_grid

from vpopt.cli import main
from vpopt.experiment.grid import _old_rows
from vpopt.experiment.grid_config import from_dict, load_grid
from vpopt.experiment.records import paper_label
from vpopt.objective.budget import PRESETS
from vpopt.study.config import from_dict as study_from_dict


def test_shipped_grid_files_load():
    paper = load_grid(REPO / "studies" / "table3.toml")
    quick = load_grid(REPO / "studies" / "table3-quick.toml")
    smoke = load_grid(REPO / "studies" / "table3-smoke.toml")
    assert paper.budget.name == "paper" and quick.budget.name == "quick"
    assert smoke.budget.name == "smoke" and len(smoke.jobs()) == 4
    for cfg in (paper, quick):
        assert cfg.seeds == 4 and cfg.n_jobs == 2
        assert [(v.theta, v.phi) for v in cfg.grid.viewpoints()] == [
            (0, 30), (45, 30), (90, 30), (0, 45), (45, 45), (90, 45)]
        assert [paper_label(v.theta, v.phi) for v in cfg.grid.viewpoints()] == list("abcdef")
    assert quick.name == "table3-quick" and len(quick.jobs()) == 24


def test_seeds_are_the_study_seed_list():
    grid = from_dict({"seeds": 4, "root_seed": 3})
    study = study_from_dict({"root_seed": 3, "seeds_per_trial": 2})
    assert grid.seed_list() == study.seed_list()[:4]
    assert from_dict({"seeds": 6, "root_seed": 3}).seed_list()[:4] == grid.seed_list()


def test_committed_grid_keeps_its_seeds_and_identity():
    """The committed reproduction resumes: its seeds and viewpoints, its rows read back."""
    report = REPO / "reports" / "table3-quick"
    meta = json.loads((report / "grid.json").read_text())
    cfg = load_grid(REPO / "studies" / "table3-quick.toml")
    assert cfg.seed_list() == meta["seeds"]
    identity = json.loads(json.dumps(cfg.identity()))
    for key in ("objective", "grid", "scene", "seeds"):  # budgets gained fields since
        assert identity[key] == meta["identity"][key], key
    assert len(_old_rows(report / "runs.csv")) == 23  # kept by cache key on a re-run


def test_flags_override_the_file(tmp_path):
    path = write_grid(tmp_path / "g.toml")
    cfg = load_grid(path, {"seeds": 2, "n_jobs": 3, "budget": "quick", "name": "other",
                           "runs_dir": "elsewhere", "reports_dir": None})
    assert (cfg.seeds, cfg.n_jobs, cfg.budget.name, cfg.name, cfg.runs_dir) == (
        2, 3, "quick", "other", "elsewhere")
    assert cfg.report_dir == tmp_path / "reports" / "other"


@pytest.mark.parametrize("data, words", [
    ({"grid": {"phis": [30, 95]}}, ["grid.phis", "95", "(0, 90]"]),
    ({"grid": {"phis": [0]}}, ["grid.phis", "tilt 0", "(0, 90]"]),
    ({"grid": {"phis": [-10]}}, ["grid.phis", "-10"]),
    ({"grid": {"thetas": []}}, ["grid.thetas", "empty"]),
    ({"grid": {"phis": []}}, ["grid.phis", "empty"]),
    ({"grid": {"thetas": [0, 360]}}, ["grid.thetas", "repeats"]),
    ({"grid": {"thetas": ["0"]}}, ["grid.thetas", "'0'"]),
    ({"grid": {"radius": -1}}, ["grid.radius", "-1"]),
    ({"grid": {"tilts": [30]}}, ["unknown", "'tilts'", "allowed", "phis"]),
    ({"seed": 4}, ["unknown grid key 'seed'", "seeds"]),
    ({"seeds": "4"}, ["GridConfig.seeds", "expected int", "'4'"]),
    ({"seeds": 0}, ["seeds", "[1, 1000]", "0"]),
    ({"n_jobs": 0}, ["n_jobs", "0"]),
    ({"budget": {"preset": "huge"}}, ["[budget]", "'huge'", ", ".join(PRESETS)]),
    ({"budget": {"generation": 5}}, ["[budget]", "'generation'"]),
    ({"stats": {"test": "ttest"}}, ["stats.test", "welch"]),
    ({"scene": {"radius": 2}}, ["[scene]", "radius", "[grid]"]),
    ({"grid": "0, 45"}, ["[grid] must be a table"]),
    ({"objective": "not a ref"}, ["objective", "module:attribute"]),
])
def test_bad_values_name_key_value_and_allowed(data, words):
    with pytest.raises(ValueError) as info:
        from_dict(data)
    for word in words:
        assert word in str(info.value), (word, str(info.value))


@pytest.mark.parametrize("grid, words", [
    ("thetas = [0, 45]\nphis = [30, 120]", ["grid.phis", "120", "(0, 90]"]),
    ("thetas = []\nphis = [30]", ["grid.thetas", "empty"]),
])
def test_cli_rejects_bad_grid_files(tmp_path, capsys, grid, words):
    path = write_grid(tmp_path / "bad.toml", grid=grid)
    rc = main(["grid", str(path), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("vpopt grid: error: ") and err.count("\n") == 1
    for word in words + [str(path)]:
        assert word in err
    assert not (tmp_path / "reports").exists()  # nothing ran


def test_cli_rejects_bad_flags_and_files(tmp_path, capsys):
    assert main(["grid", str(tmp_path / "missing.toml")]) == 2
    assert "cannot read grid file" in capsys.readouterr().err
    (tmp_path / "broken.toml").write_text("name = \n")
    assert main(["grid", str(tmp_path / "broken.toml")]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    path = write_grid(tmp_path / "g.toml")
    assert main(["grid", str(path), "--format", "md,pdf"]) == 2
    assert "pdf" in capsys.readouterr().err
    assert main(["grid", str(path), "--budget", "huge"]) == 2
    assert "'huge'" in capsys.readouterr().err
