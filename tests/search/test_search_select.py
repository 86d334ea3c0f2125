"""The confirm stage's select rule: a race on the study's seeds that ends in a decision.

Real Optuna studies on the synthetic wrapped-peak objective (seconds); the race itself is
``vpopt.stats.select`` (its guarantee is tested in tests/stats/test_stats_select.py).
"""

from __future__ import annotations

import json
from collections import Counter

import pytest
from search_helpers import calls, write_study

from vpopt.decision import confirm as confirm_module
from vpopt.study.config import load_study
from vpopt.study.run import run_study

#: a small race: 3 seeds a stage-one, delta wide enough for the synthetic noise
RACE = {"confirm__rule": "select", "confirm__delta": 0.6, "confirm__first_stage": 3,
        "confirm__max_seeds": 12, "n_trials": 10}


def _best(tmp_path, **changes):
    path = write_study(tmp_path, **{**RACE, **changes})
    result = run_study(load_study(path, {}), progress=False)
    return json.loads(result.best_json.read_text())


def test_the_race_decides_and_records_every_contestant(tmp_path):
    best = _best(tmp_path)
    sel = best["selection"]
    assert sel["rule"] == "select" and sel["delta"] == 0.6
    assert sel["source"] == "confirm.delta (reward units)"
    labels = [c["label"] for c in sel["contestants"]]
    assert labels[-1] == best["baseline"]["label"]  # the baseline is one of them
    seeds = best["provenance"]["seeds"]
    for c in sel["contestants"]:
        assert c["seeds"] == seeds[:c["n_seeds"]]  # a prefix of the study's seed list
        assert c["n_seeds"] >= 3
        assert c["survivor"] == (c["eliminated_after_seeds"] is None)
    rec = best["recommendation"]
    assert rec["verdict"] in ("selected", "equivalent", "max_seeds")
    assert rec["label"] in labels
    words = {"selected": "within δ = 0.6 of the best", "equivalent": "equivalent within δ",
             "max_seeds": "max_seeds reached"}[rec["verdict"]]
    assert words in rec["statement"]
    members = best["as_good_as_best"]["members"]
    assert any(m["label"] == rec["label"] for m in members)
    assert all("equivalent_to_recommendation" in m for m in members)


def test_a_cap_at_the_first_stage_ends_with_max_seeds(tmp_path):
    best = _best(tmp_path, confirm__delta=0.01, confirm__max_seeds=3)
    rec = best["recommendation"]
    assert rec["verdict"] == "max_seeds" and rec["guaranteed"] is False
    assert "max_seeds reached (3 seeds): these remain:" in rec["statement"]
    assert all(c["n_seeds"] == 3 for c in best["selection"]["contestants"])


def test_a_wide_zone_selects_after_the_first_stage(tmp_path):
    best = _best(tmp_path, confirm__delta=50.0)
    rec = best["recommendation"]
    assert rec["verdict"] in ("selected", "equivalent") and rec["guaranteed"]
    assert best["selection"]["selection"]["stage"] == 3


def test_a_killed_race_resumes_without_running_a_seed_twice(tmp_path, monkeypatch):
    reference = _best(tmp_path / "whole")
    real, batches = confirm_module.store_batch, {"n": 0}

    def die_after_two(*args, **kwargs):
        if batches["n"] == 2:
            raise KeyboardInterrupt  # as Ctrl-C or SIGTERM would, mid-race
        batches["n"] += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(confirm_module, "store_batch", die_after_two)
    path = write_study(tmp_path / "killed", **RACE)
    with pytest.raises(KeyboardInterrupt):
        run_study(load_study(path, {}), progress=False)
    monkeypatch.setattr(confirm_module, "store_batch", real)
    resumed = json.loads(run_study(load_study(path, {}), progress=False)
                         .best_json.read_text())
    computed = Counter(calls(tmp_path / "killed"))
    assert computed and max(computed.values()) == 1  # no run computed twice
    assert resumed["selection"]["contestants"] == reference["selection"]["contestants"]
    assert resumed["recommendation"]["statement"] == reference["recommendation"]["statement"]


def test_the_report_shows_the_race_and_exports_it(tmp_path):
    import pandas as pd

    from vpopt.report.build import build_report

    best = _best(tmp_path)
    folder = tmp_path / "reports" / "synthetic"
    build_report(folder, renders=False, plots=False)
    race = pd.read_csv(folder / "selection.csv")
    assert list(race["label"]) == [c["label"] for c in best["selection"]["contestants"]]
    assert list(race["n_seeds"]) == [c["n_seeds"] for c in best["selection"]["contestants"]]
    summary = (folder / "summary.md").read_text()
    assert "Confirm stage, select rule" in summary
    assert best["recommendation"]["statement"].split(":")[0] in summary


def test_one_seed_per_trial_finishes_and_says_why_there_is_no_map(tmp_path):
    best = _best(tmp_path, seeds_per_trial=1, confirm__delta=50.0)
    assert "worse_region" not in best
    assert "two or more seeds" in best["worse_region_note"]



def _race_on(tmp_path, scores, n_jobs):
    """run_race over three contestants whose run of seed ``s`` scores ``scores[i][s]``, in
    batches of ``n_jobs``: ``(selection, table, batches run, runs ahead)``."""
    from vpopt.decision import race
    from vpopt.scene.viewpoint import Viewpoint

    config = load_study(write_study(tmp_path / f"n{n_jobs}", n_jobs=n_jobs,
                                    confirm__first_stage=4, confirm__max_seeds=30), {})
    targets = [(f"c{i}", Viewpoint(theta=10.0 * i, phi=30.0)) for i in range(3)]
    index = {vp: i for i, (_, vp) in enumerate(targets)}
    made, seeds, known = [], list(range(30)), {}

    def run_batch(chunk):
        assert len(chunk) <= n_jobs
        made.append([(index[vp], s) for _, vp, s in chunk])
        return [{"score": float(scores[index[vp]][s])} for _, vp, s in chunk]

    sel, table = race.run_race(config, targets, seeds, known, run_batch, 1.0)
    return sel, table, made, race.ahead_count(targets, table, seeds, known)


def test_the_race_fills_idle_processes_ahead_without_changing_its_decision(tmp_path):
    import numpy as np

    # three close contestants: all three survive stage after stage (26 of them)
    scores = np.random.default_rng(3).normal([[0.0], [-0.2], [-0.4]], 1.0, size=(3, 30))
    sel1, table1, made1, ahead1 = _race_on(tmp_path, scores, 1)
    sel2, table2, made2, ahead2 = _race_on(tmp_path, scores, 2)
    assert sel1.eliminated_at[2] > 20  # three survivors for many stages
    assert (sel1, table1) == (sel2, table2)  # run ahead or not, the same decision
    runs1 = [r for b in made1 for r in b]
    runs2 = [r for b in made2 for r in b]
    assert ahead1 == 0 and len(runs1) == sum(map(len, table1))
    assert len(set(runs2)) == len(runs2)  # no run twice
    assert len(runs2) == sum(map(len, table2)) + ahead2  # every extra run counted
    # three survivors and two processes, yet no batch ran one seed but perhaps the last
    assert all(len(b) == 2 for b in made2[:-1])
