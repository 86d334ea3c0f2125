"""``vpopt study``'s last lines lead with the decision in best.json's words, details after.

Real studies on the synthetic wrapped-peak objective (seconds each), run through the CLI;
the committed sphere study's best.json for a decided race at the standard budget.
"""

from __future__ import annotations

import json
from pathlib import Path

from search_helpers import ROOT, write_study

from vpopt.cli import main
from vpopt.study.cli import _decision_line

#: a race capped at its first stage with a margin no noise allows: it cannot decide
UNDECIDED = {"confirm__rule": "select", "confirm__delta": 0.01, "confirm__first_stage": 3,
             "confirm__max_seeds": 3, "n_trials": 10}


def _study(tmp_path: Path, capsys, **changes) -> tuple[list[str], dict]:
    path = write_study(tmp_path, **changes)
    assert main(["study", str(path), "--no-progress"]) == 0
    lines = capsys.readouterr().out.splitlines()
    best = json.loads((tmp_path / "reports" / "synthetic" / "best.json").read_text())
    return lines, best


def test_an_undecided_race_says_why_and_what_could_decide_it(tmp_path, capsys):
    lines, best = _study(tmp_path, capsys, **UNDECIDED)
    rec = best["recommendation"]
    assert rec["verdict"] == "max_seeds"
    assert lines[0].startswith("no decision yet: max_seeds reached (3 seeds)")
    assert rec["statement"] in lines[0]
    assert "raise [confirm] max_seeds, now 3, and run the same command again" in lines[0]
    assert lines[1].startswith("study synthetic: 10/10 complete trials")
    assert not any(line.startswith("answer (") for line in lines)  # said once, first
    # what the line says would decide it does go on: the same command with more seeds
    lines, best = _study(tmp_path, capsys, **{**UNDECIDED, "confirm__max_seeds": 6})
    assert max(c["n_seeds"] for c in best["selection"]["contestants"]) == 6
    assert "max_seeds reached (6 seeds)" in lines[0] or lines[0].startswith("decision (")


def test_a_fixed_confirmation_leads_with_its_answer(tmp_path, capsys):
    lines, best = _study(tmp_path, capsys)  # synthetic.toml: rule "fixed", 4 seeds
    rec = best["recommendation"]
    assert rec["verdict"] in ("candidate", "baseline", "tie")
    assert lines[0] == f"decision ({rec['verdict']}): {rec['statement']}"
    assert lines.index("confirmation:") > 1  # the details follow the decision


def test_the_committed_sphere_decision_reads_as_a_decision():
    best = json.loads((ROOT / "reports" / "sphere-standard" / "best.json").read_text())
    line = _decision_line(best)
    assert line.startswith("decision (selected): Choose candidate-1 (θ = 242.3°, φ = 10.0°)")
    assert "within δ = 1.55 of the best of these 4 viewpoints" in line
