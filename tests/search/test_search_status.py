"""``vpopt status``: a study's standing read from its storage, beside a running study.

Real Optuna studies on the synthetic objective (seconds) and the committed sphere-standard
study; the race state must be the one the race itself reaches (best.json).
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import pytest
from search_helpers import ROOT, write_study

from vpopt.cli import main
from vpopt.decision import confirm as confirm_module
from vpopt.search.storage import open_storage
from vpopt.study.config import load_study
from vpopt.study.run import run_study

RACE = {"confirm__rule": "select", "confirm__delta": 0.6, "confirm__first_stage": 3,
        "confirm__max_seeds": 12, "n_trials": 10}
LINE = re.compile(r"^  (\S+) \(theta=.*\): (\d+) seeds, mean (-?[\d.]+) \(sd .*\), (.*)$")


def _status(capsys, path: Path) -> tuple[int, str]:
    rc = main(["status", str(path)])
    return rc, capsys.readouterr().out


def _contestants(out: str) -> dict[str, tuple[int, float, str]]:
    found = [LINE.match(line) for line in out.splitlines()]
    return {m[1]: (int(m[2]), float(m[3]), m[4]) for m in found if m}


def _agrees_with_best(out: str, best: dict) -> None:
    shown = _contestants(out)
    assert list(shown) == [c["label"] for c in best["selection"]["contestants"]]
    for c in best["selection"]["contestants"]:
        n, mean, fate = shown[c["label"]]
        assert n == c["n_seeds"] and mean == pytest.approx(c["mean"], abs=5e-4)
        after = c["eliminated_after_seeds"]
        assert fate == ("in" if after is None else f"eliminated after {after} seeds")


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_paused_race_shows_its_standing_and_the_resumed_race_agrees(tmp_path, capsys,
                                                                      monkeypatch):
    path = write_study(tmp_path, **RACE)
    real, batches = confirm_module.store_batch, {"n": 0}

    def die_in_stage_two(*args, **kwargs):
        if batches["n"] == 8:  # the first stage is 7 batches of one run
            raise KeyboardInterrupt  # as Ctrl-C or SIGTERM would, mid-race
        batches["n"] += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(confirm_module, "store_batch", die_in_stage_two)
    with pytest.raises(KeyboardInterrupt):
        run_study(load_study(path, {}), progress=False)
    db = tmp_path / "reports" / "synthetic" / "study.db"
    before = _digest(db)
    rc, out = _status(capsys, path)
    assert rc == 0 and _digest(db) == before  # it reads, never writes
    assert "trials: 10/10 complete, 0 running, 0 failed" in out
    assert "confirm (select, δ = 0.6, alpha = 0.05, max_seeds 12)" in out
    assert len(_contestants(out)) >= 2
    assert "undecided: the next stage needs" in out or "the race is decided" in out
    assert "decision: none yet (no best.json)" in out

    monkeypatch.setattr(confirm_module, "store_batch", real)
    best = json.loads(run_study(load_study(path, {}), progress=False).best_json.read_text())
    rc, out = _status(capsys, path)
    _agrees_with_best(out, best)
    assert best["recommendation"]["statement"] in out


def test_it_reads_a_study_whose_lock_another_process_holds(tmp_path, capsys):
    path = write_study(tmp_path, **{**RACE, "n_trials": 3, "confirm__n_candidates": 0})
    config = load_study(path, {})
    run_study(config, progress=False)
    with open_storage(config.storage_url, config.storage):  # as a running study holds it
        rc, out = _status(capsys, path)
    line = next(x for x in out.splitlines() if x.startswith("trials:"))
    assert rc == 0 and line.startswith("trials: 3/3 complete, 0 running, 0 failed")
    assert "to go" not in line  # the search is done
    assert "compute (compute_s): search 6 runs" in out


def test_the_committed_race_is_the_one_best_json_records(capsys):
    rc, out = _status(capsys, ROOT / "studies" / "sphere-standard.toml")
    best = json.loads((ROOT / "reports" / "sphere-standard" / "best.json").read_text())
    assert rc == 0
    _agrees_with_best(out, best)
    assert "search 60 runs" in out and "confirm 50 runs" in out


def test_a_study_never_started_is_an_error_naming_the_storage(tmp_path, capsys):
    path = write_study(tmp_path, **RACE)
    assert main(["status", str(path)]) == 2
    err = capsys.readouterr().err
    assert "no study storage at" in err and "study.db" in err
    assert not (tmp_path / "reports" / "synthetic" / "study.db").exists()  # none created


def test_a_reader_that_leaves_early_ends_it_quietly():
    """``vpopt status ... | head``: the closed pipe is not reported as vpopt's error."""
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "vpopt.cli", "status",
                             str(ROOT / "studies" / "sphere-standard.toml")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    proc.stdout.close()  # before it writes a line
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 141 and b"error" not in err


def test_it_counts_against_the_trials_the_latest_study_asked_for(tmp_path, capsys):
    path = write_study(tmp_path, **{**RACE, "n_trials": 2, "confirm__n_candidates": 0})
    run_study(load_study(path, {"n_trials": 3}), progress=False)  # vpopt study --n-trials 3
    rc, out = _status(capsys, path)
    line = next(x for x in out.splitlines() if x.startswith("trials:"))
    assert rc == 0 and line.startswith("trials: 3/3 complete")
    assert "the latest vpopt study asked for 3; the file says 2" in line
