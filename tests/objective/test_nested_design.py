"""The committed nested design (benchmarks/fidelity-results/nested-standard) rebuilds from
its cells: the analysis of docs/fidelity.md, "Where standard's noise comes from"."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CELLS = ROOT / "benchmarks" / "fidelity-results" / "nested-standard"


def _bench():
    spec = importlib.util.spec_from_file_location("bench_nested",
                                                  ROOT / "benchmarks" / "bench_nested.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_committed_nested_design_rebuilds_from_its_cells():
    bench = _bench()
    committed = json.loads((CELLS / "design.json").read_text())
    w, c = committed["world_seeds"], committed["controller_seeds"]
    cells = bench.load_cells(CELLS, w, c)
    assert len(cells) == len(bench.VIEWS) * w * c
    assert all(r["status"] == "ok" and r["curve"] for r in cells.values())
    got = bench._finite(bench.analyse(cells, w, c, 60))
    for mine, theirs in zip(got["rows"], committed["rows"], strict=True):
        assert mine.keys() == theirs.keys()
        for key, value in theirs.items():
            assert mine[key] == (pytest.approx(value) if value is not None else None), key
    # what docs/fidelity.md says: the world model holds most of the within-view noise
    full = committed["rows"][-1]
    assert full["share_within_world_model_low"] > 0.75 and full["best_k"] == 1
