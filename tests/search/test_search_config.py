"""The study file: parsing, defaults, flag overrides and every kind of bad input."""

from __future__ import annotations

import pytest
from search_helpers import ROOT, study_data, toml_dumps, write_study

from vpopt import stats
from vpopt.decision.config import ConfirmConfig
from vpopt.objective.budget import PRESETS
from vpopt.search.config import SAMPLER_NAMES, SamplerConfig
from vpopt.search.factory import SAMPLERS, grid_values, make_sampler
from vpopt.search.space import SearchSpace
from vpopt.study.config import load_study


@pytest.mark.parametrize("name", ["demo", "sphere-quick", "sphere-paper"])
def test_shipped_study_files_are_valid(name):
    config = load_study(ROOT / "studies" / f"{name}.toml")
    assert config.name == name
    assert config.objective == "vpopt.objective:evaluate"
    assert config.source_text.startswith("#")


def test_synthetic_file_and_derived_values(tmp_path):
    config = load_study(write_study(tmp_path))
    assert config.name == "synthetic"
    assert config.budget.name == "smoke"
    assert config.search.zone().periodic
    assert config.storage_url == f"sqlite:///{tmp_path}/reports/synthetic/study.db"
    seeds = config.seed_list()
    assert len(seeds) == max(config.seeds_per_trial, config.confirm.seeds)
    assert len(set(seeds)) == len(seeds)


def test_seed_list_is_prefix_stable_and_follows_root_seed(tmp_path):
    short = load_study(write_study(tmp_path, confirm__seeds=2)).seed_list()
    long = load_study(write_study(tmp_path, confirm__seeds=10)).seed_list()
    other = load_study(write_study(tmp_path, root_seed=8)).seed_list()
    assert long[:len(short)] == short
    assert other[:2] != short[:2]


def test_flags_override_the_file(tmp_path):
    path = write_study(tmp_path, budget__generations=20)
    config = load_study(path, {"n_trials": 5, "n_jobs": 2, "seeds": 3, "confirm": 0,
                               "storage": "postgresql://u:secret@h/db", "sampler": "tpe",
                               "budget": "quick", "name": "other"})
    assert (config.n_trials, config.n_jobs, config.seeds_per_trial) == (5, 2, 3)
    assert config.confirm.n_candidates == 0
    assert config.storage.url == "postgresql://u:secret@h/db"
    assert config.sampler.name == "tpe"
    assert config.budget.name == "quick"  # --budget replaces the table, overrides and all
    assert config.name == "other"
    assert load_study(path, {"n_trials": None}).n_trials == 12  # None: flag not given


def test_shorthand_tables(tmp_path):
    data = study_data(tmp_path)
    data.update(sampler="random", budget="smoke", storage="sqlite:///x.db")
    path = tmp_path / "s.toml"
    path.write_text(toml_dumps(data))
    config = load_study(path)
    assert (config.sampler.name, config.budget.name, config.storage.url) == (
        "random", "smoke", "sqlite:///x.db")


def test_radius_range_is_searched(tmp_path):
    config = load_study(write_study(tmp_path, search__radius=[1.2, 2.0]))
    zone = config.search.zone()
    assert zone.radius_searched and zone.radius == (1.2, 2.0)
    assert "radius" in grid_values(config.search)


BAD = [
    ({"n_trails": 5}, ["n_trails", "allowed"]),
    ({"search__pann": [0, 360]}, ["[search]", "pann", "allowed: pan, radius, tilt"]),
    ({"budget__generationz": 3}, ["[budget]", "generationz"]),
    ({"scene__fov": "wide"}, ["fov", "'wide'", "float"]),
    ({"n_trials": "5"}, ["n_trials", "'5'", "int"]),
    ({"warm_start": 1}, ["warm_start", "bool"]),
    ({"search__tilt": [0, 95]}, ["tilt", "0 < low < high <= 90", "[0, 95]"]),
    ({"search__tilt": [30, 30]}, ["tilt", "[30, 30]"]),
    ({"search__pan": [0, 400]}, ["pan", "[0, 400]"]),
    ({"search__radius": -1}, ["radius", "-1"]),
    ({"n_trials": 0}, ["n_trials", ">= 1", "0"]),
    ({"sampler__name": "annealing"}, ["sampler", "'annealing'", "sphere-gp"]),
    ({"objective": "no colon"}, ["objective", "'no colon'", "module:attribute"]),
    ({"scene__radius": 1.5}, ["radius", "[search]"]),
    ({"confirm__seeds": 1}, ["confirm.seeds", ">= 2", "1"]),
    ({"confirm__baseline": "z"}, ["baseline", "'z'", "best-grid"]),
    ({"confirm__test": "ttest"}, ["confirm.test", "'ttest'", "paired"]),
    ({"confirm__rule": "best"}, ["confirm.rule", "'best'", "select, fixed"]),
    ({"confirm__delta": 0.0}, ["confirm.delta", "> 0", "0.0"]),
    ({"confirm__delta": -1}, ["confirm.delta", "> 0", "-1"]),
    ({"confirm__delta": float("inf")}, ["confirm.delta", "finite", "inf"]),
    ({"confirm__delta": float("nan")}, ["confirm.delta", "nan"]),
    ({"confirm__delta_normalised": 0.0}, ["confirm.delta_normalised", "(0, 1]"]),
    ({"confirm__max_seeds": 5, "confirm__first_stage": 10},
     ["confirm.max_seeds", ">= confirm.first_stage (10)", "5"]),
    ({"storage__url": "nowhere"}, ["storage.url", "'nowhere'"]),
    ({"name": "a b"}, ["name", "'a b'"]),
    ({"budget__preset": "huge"}, ["budget", "'huge'", ", ".join(PRESETS)]),
]


@pytest.mark.parametrize(("changes", "words"), BAD, ids=[str(c) for c, _ in BAD])
def test_bad_values_name_the_key_and_value(tmp_path, changes, words):
    with pytest.raises(ValueError) as info:
        load_study(write_study(tmp_path, **changes))
    message = str(info.value)
    assert "study.toml" in message
    for word in words:
        assert word in message, f"{word!r} not in {message!r}"


def test_not_toml_and_missing_file(tmp_path):
    (tmp_path / "broken.toml").write_text("name = [unclosed\n")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_study(tmp_path / "broken.toml")
    with pytest.raises(ValueError, match="cannot read study file"):
        load_study(tmp_path / "missing.toml")


def test_bad_flag_values(tmp_path):
    path = write_study(tmp_path)
    with pytest.raises(ValueError, match=r"n_trials must be an integer >= 1, got 0"):
        load_study(path, {"n_trials": 0})
    with pytest.raises(ValueError, match=r"unknown budget 'fast'"):
        load_study(path, {"budget": "fast"})
    with pytest.raises(ValueError, match=r"n_jobs must be >= 1 or -1"):
        load_study(path, {"n_jobs": 0})


def test_tables_agree_with_other_layers():
    assert set(SAMPLER_NAMES) == set(SAMPLERS)
    for name in SAMPLERS:
        make_sampler(SamplerConfig(name=name), SearchSpace(), seed=1)


def test_confirm_and_report_read_the_one_list_of_tests():
    from vpopt.stats import StatsSpec

    # Every test vpopt.stats offers is accepted by the study file and the report ...
    for name in stats.TESTS:
        assert ConfirmConfig(test=name).test == name
        assert StatsSpec(test=name).test == name
    for name in stats.CORRECTIONS:
        assert StatsSpec(correction=name).correction == name
    # ... and a name it does not offer is refused by both, with the list it does.
    allowed = ", ".join(stats.TESTS)
    with pytest.raises(ValueError, match=f"confirm.test must be one of {allowed}"):
        ConfirmConfig(test="t-test")
    with pytest.raises(ValueError, match=f"stats.test must be one of {allowed}"):
        StatsSpec(test="t-test")
    # The defaults are the stats package's (issue 11): paired by seed in the confirm stage.
    assert ConfirmConfig().test == stats.DEFAULT_PAIRED_TEST
    assert StatsSpec().test == stats.DEFAULT_TEST
    assert StatsSpec().correction == stats.DEFAULT_CORRECTION


def test_grid_outside_the_space_is_refused():
    with pytest.raises(ValueError, match="outside the search space"):
        grid_values(SearchSpace(pan=(180.0, 270.0)))


def test_identity_tracks_what_makes_trials_comparable(tmp_path):
    a = load_study(write_study(tmp_path))
    b = load_study(write_study(tmp_path, n_trials=40, n_jobs=2, sampler__name="tpe"))
    c = load_study(write_study(tmp_path, budget__generations=8))
    assert a.identity() == b.identity()
    assert a.identity() != c.identity()


def test_grid_sampler_caps_n_trials(tmp_path):
    with pytest.raises(ValueError, match=r"n_trials must be <= 6 with sampler 'grid'"):
        load_study(write_study(tmp_path, sampler__name="grid", n_trials=7))
