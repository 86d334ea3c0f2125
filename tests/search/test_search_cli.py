"""``vpopt study`` in a subprocess: bad files and flags fail clearly and damage nothing."""

from __future__ import annotations

import pytest
from search_helpers import run_cli, snapshot, sqlite_url, write_study

from vpopt.study.config import load_study
from vpopt.study.run import run_study


@pytest.fixture(scope="module")
def existing(tmp_path_factory):
    """A finished 3-trial study whose trials every bad command must leave alone."""
    tmp = tmp_path_factory.mktemp("existing")
    path = write_study(tmp, n_trials=3, warm_start=False, confirm__n_candidates=0)
    run_study(load_study(path), progress=False)
    return tmp, snapshot(sqlite_url(tmp), "synthetic")


CASES = {
    "unknown key": ({"n_trails": 4}, [], ["n_trails"]),
    "wrong type": ({"seeds_per_trial": "two"}, [], ["seeds_per_trial", "'two'", "int"]),
    "tilt outside (0, 90]": ({"search__tilt": [10, 120]}, [], ["search.tilt", "[10, 120]"]),
    "n_trials 0 (flag)": ({}, ["--n-trials", "0"], ["n_trials", "got 0"]),
    "unknown sampler (flag)": ({}, ["--sampler", "bayes"], ["sampler", "'bayes'", "tpe"]),
    "unknown sampler (file)": ({"sampler__name": "bayes"}, [], ["sampler", "'bayes'"]),
    "unknown objective module": ({"objective": "nowhere.at_all:evaluate"}, [],
                                 ["objective", "nowhere.at_all", "cannot import"]),
    "missing objective function": ({"objective": "vpopt.objective.synthetic:nope"}, [],
                                   ["objective", "'nope'"]),
    "other budget, same study": ({}, ["--budget", "quick"], ["already exists", "budget"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_fails_clearly_and_leaves_the_study(existing, case):
    tmp, before = existing
    changes, flags, words = CASES[case]
    path = write_study(tmp, "bad.toml", n_trials=3, warm_start=False,
                       confirm__n_candidates=0, **changes)
    proc = run_cli(str(path), *flags, cwd=tmp)
    assert proc.returncode == 2, proc.stderr
    err = proc.stderr.strip()
    assert err.startswith("vpopt study: error:") and "Traceback" not in err
    assert len(err.splitlines()) == 1
    for word in words:
        assert word in err, f"{word!r} not in {err!r}"
    assert snapshot(sqlite_url(tmp), "synthetic") == before


def test_help_names_the_dashboard(tmp_path):
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "vpopt.cli", "study", "--help"],
                         capture_output=True, text=True, check=True).stdout
    for flag in ("--n-trials", "--storage", "--n-jobs", "--budget", "--confirm", "--seeds"):
        assert flag in out
    assert "optuna-dashboard sqlite:///reports/<study>/study.db" in out
