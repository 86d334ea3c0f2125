"""End to end with the real objective: ``vpopt grid`` on a reduced smoke grid (4 runs).

One session fixture (``real_grid``) runs ``studies/table3-smoke.toml`` through the CLI;
these tests check every file of the report, that its numbers are the statistics
layer's, that the HTML is self-contained, that a re-run recomputes nothing and that the
analysis notebook runs top to bottom on the result.
"""

from __future__ import annotations

import subprocess
import sys
from html.parser import HTMLParser

import numpy as np
import pandas as pd
import pytest
from report_helpers import REPO, SMOKE_GRID, digest

from vpopt import stats
from vpopt.experiment.grid import run_grid
from vpopt.experiment.grid_config import load_grid
from vpopt.stats import StatsSpec

# The real objective: ~75 s for the grid on 2 cores. `.ci/run` runs these (-m slow).
pytestmark = pytest.mark.slow

FILES = ["runs.csv", "curves.csv", "grid.json", "summary.md", "summary.html",
         "viewpoints.csv", "viewpoints.json", "comparisons.csv", "table.tex", "table3.csv",
         "agreement.csv"]
PLOTS = ["plane", "forest", "curves_all", "curves_theta", "curves_phi", "views"]


class Links(HTMLParser):
    """Every ``src``/``href`` value and the tags of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.refs: list[str] = []
        self.tags: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self.refs += [v or "" for k, v in attrs if k in ("src", "href")]


def test_real_grid_writes_every_file(real_grid):
    assert real_grid["rc"] == 0
    d = real_grid["report_dir"]
    for name in FILES:
        assert (d / name).stat().st_size > 0, name
    for name in PLOTS:
        for ext in ("png", "svg"):
            assert (d / "plots" / f"{name}.{ext}").stat().st_size > 0, (name, ext)
    runs = pd.read_csv(d / "runs.csv")
    assert len(runs) == 4 and set(runs["stage"]) == {"grid"} and not runs["cached"].any()
    assert set(runs["objective"]) == {"vpopt.objective:evaluate"}
    assert runs["normalised_score"].notna().all()


def test_real_table_cells_are_the_stats_estimates(real_grid):
    d = real_grid["report_dir"]
    runs = pd.read_csv(d / "runs.csv")
    summary = stats.summarize(runs, rng=StatsSpec().rng()).set_index("key")
    cells = pd.read_csv(d / "table3.csv").set_index("key").loc[summary.index]
    np.testing.assert_allclose(cells["estimate"], summary["mean"], atol=1e-12, rtol=0)
    np.testing.assert_allclose(cells["low"], summary["low"], atol=1e-12, rtol=0)
    np.testing.assert_allclose(cells["high"], summary["high"], atol=1e-12, rtol=0)
    norm = runs.groupby(["theta", "phi"])["normalised_score"].mean().to_numpy()
    views = pd.read_csv(d / "viewpoints.csv").sort_values(["theta", "phi"])
    np.testing.assert_allclose(views["normalised_estimate"], norm, atol=1e-12, rtol=0)
    comps = pd.read_csv(d / "comparisons.csv")
    assert list(comps["question"]) == ["tilt 30° vs 45° at pan 90°"]
    md = (d / "summary.md").read_text()
    assert "-3.06" in md and "-3.83" in md  # the paper's values beside our partial grid


def test_real_html_is_self_contained(real_grid):
    page = (real_grid["report_dir"] / "summary.html").read_text()
    parser = Links()
    parser.feed(page)
    parser.close()
    assert parser.refs and not [r for r in parser.refs if "http://" in r or "https://" in r]
    images = [r for r in parser.refs if r.startswith("data:image/png;base64,")]
    assert len(images) == len(PLOTS) and len(parser.refs) == len(images)
    assert "table" in parser.tags and "link" not in parser.tags and "script" not in parser.tags


def test_real_rerun_recomputes_nothing(real_grid):
    d = real_grid["report_dir"]
    config = load_grid(SMOKE_GRID, {"runs_dir": str(real_grid["runs_dir"]),
                                    "reports_dir": str(real_grid["reports_dir"])})
    result = run_grid(config, progress=False)
    assert result.n_computed == 0 and result.n_cached == 4 and not result.failures
    assert all(r["cached"] for r in result.records)
    assert digest(d / "runs.csv") == real_grid["runs_digest"]
    assert digest(d / "curves.csv") == real_grid["curves_digest"]


def _ensure_kernel() -> None:
    from jupyter_client.kernelspec import KernelSpecManager

    if "python3" not in KernelSpecManager().find_kernel_specs():
        subprocess.run([sys.executable, "-m", "ipykernel", "install", "--sys-prefix"],
                       check=True, capture_output=True)


def test_notebook_runs_on_the_smoke_results(real_grid, monkeypatch):
    import nbclient
    import nbformat

    _ensure_kernel()
    monkeypatch.setenv("VPOPT_REPORT_DIR", str(real_grid["report_dir"]))
    path = REPO / "notebooks" / "analysis.ipynb"
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=180, kernel_name="python3",
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute()  # raises CellExecutionError on the first failing cell
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.get("outputs", []))
    assert "grid report 'table3-smoke': 4 runs" in text
