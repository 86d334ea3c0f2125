"""The report's Result says what the runs can and cannot tell apart."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from vpopt.cli import main

REPO = Path(__file__).resolve().parents[2]
TABLE3_QUICK = REPO / "reports" / "table3-quick"


def test_grid_that_cannot_tell_viewpoints_apart_says_so(tmp_path):
    """The committed quick grid: every Holm-corrected p is 1, so no "highest mean" claim."""
    if not (TABLE3_QUICK / "runs.csv").exists():
        pytest.skip("the committed table3-quick reproduction is not there")
    d = tmp_path / "table3-quick"
    shutil.copytree(TABLE3_QUICK, d)
    assert main(["report", str(d), "--no-renders"]) == 0
    md = (d / "summary.md").read_text()
    result = md.split("## Result", 1)[1].split("\n## ", 1)[0]
    assert "The grid cannot tell its viewpoints apart" in result
    assert "smallest difference these seeds could detect" in result
    assert "Highest mean score" not in result
    assert "As good as the best" in result and "familywise alpha 0.05" in result
