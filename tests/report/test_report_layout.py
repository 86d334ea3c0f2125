"""Report statistics and layout on synthetic runs: Table III, tests, claims, formats."""

from __future__ import annotations

import json
import os

import numpy as np
import pandas as pd
from report_helpers import REPO

from vpopt import stats
from vpopt.cli import main
from vpopt.experiment.records import RUN_COLUMNS
from vpopt.experiment.runner import machine_info
from vpopt.report.analysis import _seeds, analyse
from vpopt.report.data import load_report
from vpopt.report.paper import PAPER_TABLE3
from vpopt.stats import StatsSpec


def runs_table(values: dict[tuple[float, float], float], seeds: int = 4, sd: float = 0.01,
               seed: int = 0) -> pd.DataFrame:
    """A grid runs table whose viewpoint means are ``values`` (plus tiny noise)."""
    rng = np.random.default_rng(seed)
    rows = []
    for (theta, phi), value in values.items():
        for i in range(seeds):
            row = dict.fromkeys(RUN_COLUMNS, "")
            row.update(study="t", stage="grid", theta=theta, phi=phi, radius=1.8, seed=100 + i,
                       seed_index=i, score=value + rng.normal(0, sd), budget="smoke")
            rows.append(row)
    return pd.DataFrame(rows, columns=RUN_COLUMNS)


def report_of(tmp_path, runs: pd.DataFrame):
    d = tmp_path / "reports" / "t"
    d.mkdir(parents=True)
    runs.to_csv(d / "runs.csv", index=False)
    return analyse(load_report(d))


def test_table_cells_are_the_stats_estimates(synthetic_grid):
    d = synthetic_grid["report_dir"]
    # The report's numbers are vpopt.stats' defaults with the report's seeded Generator.
    summary = stats.summarize(pd.read_csv(d / "runs.csv"), rng=StatsSpec().rng())
    summary = summary.set_index("key")
    cells = pd.read_csv(d / "table3.csv").set_index("key")
    views = pd.read_csv(d / "viewpoints.csv").set_index("key")
    assert len(cells) == 6 and len(views) == 6
    for frame in (cells, views):
        got = frame.loc[summary.index]
        np.testing.assert_allclose(got["estimate"], summary["mean"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(got["low"], summary["low"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(got["high"], summary["high"], rtol=0, atol=1e-12)
        assert (got["n"] == summary["n"]).all()
        assert (got["method"] == summary["method"]).all()
    assert set(views["method"]) == {stats.DEFAULT_INTERVAL}
    for _, col in cells.groupby("theta"):  # bold = the better tilt in each pan column
        assert col["best_tilt"].sum() == 1 and col.loc[col["best_tilt"], "estimate"].iloc[0] \
            == col["estimate"].max()
    paper = {(r.theta, r.phi): r.paper for r in cells.itertuples()}
    assert paper == PAPER_TABLE3


def test_comparisons_are_the_paper_pairs_holm_corrected(synthetic_grid):
    d = synthetic_grid["report_dir"]
    comps = pd.read_csv(d / "comparisons.csv")
    assert list(comps["question"]) == [
        "tilt 30° vs 45° at pan 0°", "tilt 30° vs 45° at pan 45°", "tilt 30° vs 45° at pan 90°",
        "pan 0° vs 45° at tilt 30°", "pan 0° vs 90° at tilt 30°", "pan 45° vs 90° at tilt 30°",
        "pan 0° vs 45° at tilt 45°", "pan 0° vs 90° at tilt 45°", "pan 45° vs 90° at tilt 45°"]
    pairs = list(zip(comps["a"], comps["b"], strict=True))
    redo = stats.pairwise(pd.read_csv(d / "runs.csv"), pairs=pairs, rng=StatsSpec().rng())
    for col in ("p_value", "p_adjusted", "difference_low", "difference_high"):
        np.testing.assert_allclose(comps[col], redo[col], atol=1e-12, err_msg=col)
    assert set(comps["correction"]) == {"holm"}
    assert set(comps["test"]) == {stats.DEFAULT_TEST}
    for col in ("statistic", "p_value", "hedges_g", "hedges_g_low", "hedges_g_high",
                "difference_low", "difference_high", "power", "seeds_needed", "power_note"):
        assert comps[col].notna().all(), col
    for row in comps.itertuples():
        expected = stats.seeds_needed(row.difference_estimate, row.pooled_sd,
                                      alpha=row.planning_alpha)
        assert row.seeds_needed == expected


def test_seed_search_matches_the_stats_layer():
    for d in (2.0, 0.7, 0.3):
        assert _seeds(d, 1.0, 0.01, 0.8) == stats.seeds_needed(d, 1.0, alpha=0.01)
    assert _seeds(0.0, 1.0, 0.05, 0.8) is None and _seeds(1e-4, 1.0, 0.05, 0.8) is None


def test_claims_agree_when_the_runs_follow_the_paper(tmp_path):
    a = report_of(tmp_path, runs_table(PAPER_TABLE3))
    claims = a.claims.set_index("scope")
    assert claims["agrees"].tolist() == [True] * 6
    for scope in ("pan 0°", "pan 45°", "pan 90°", "all pans", "tilt 30°"):
        assert claims.loc[scope, "significant"] is True, scope
    assert claims.loc["tilt 45°", "significant"] is None  # smallness is not a p-value claim
    assert "3 of 3 pan pairs at tilt 45° differ significantly" in claims.loc["tilt 45°", "ours"]


def test_claims_disagree_when_the_tilts_are_reversed(tmp_path):
    flipped = {(t, 75 - p): v for (t, p), v in PAPER_TABLE3.items()}  # 30 <-> 45
    claims = report_of(tmp_path, runs_table(flipped)).claims.set_index("scope")
    for scope in ("pan 0°", "pan 45°", "pan 90°", "all pans"):
        assert claims.loc[scope, "agrees"] is False, scope
        assert claims.loc[scope, "significant"] is False, scope
    assert claims.loc["all pans", "verdict"] == "disagrees in direction"
    assert claims.loc["tilt 30°", "agrees"] is True  # pan 90 still wins the (new) tilt 30
    assert claims.loc["tilt 45°", "agrees"] is False  # now the wide spread is at tilt 45


def test_partial_grid_marks_claims_untestable(tmp_path):
    part = {k: v for k, v in PAPER_TABLE3.items() if k[0] == 90.0}
    a = report_of(tmp_path, runs_table(part, sd=0.2))
    claims = a.claims.set_index("scope")
    assert claims.loc["pan 90°", "agrees"] is True
    assert claims.loc["pan 0°", "agrees"] is None and claims.loc["tilt 30°", "agrees"] is None
    assert claims.loc["all pans", "agrees"] is None
    assert len(a.comparisons) == 1


def test_exports_and_format_selection(synthetic_grid, tmp_path):
    d = synthetic_grid["report_dir"]
    doc = json.loads((d / "viewpoints.json").read_text())  # strict JSON: no NaN
    assert doc["kind"] == "grid" and len(doc["viewpoints"]) == 6
    first = doc["viewpoints"][0]
    for key in ("estimate", "low", "high", "method", "n", "seeds", "key", "theta", "phi"):
        assert key in first
    assert len(first["seeds"]) == 4 and all(isinstance(s, int) for s in first["seeds"])
    assert doc["provenance"]["budget"] == "smoke"
    tex = (d / "table.tex").read_text()
    assert r"\textbf{" in tex and r"\begin{tabular}" in tex and "Budget smoke" in tex
    md = (d / "summary.md").read_text()
    for text in ("Table III", "-3.52", "Agreement with the paper", "holm", "seeds needed",
                 "normalised", "budget: smoke", "plots/curves_all.png"):
        assert text in md, text
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / "runs.csv").write_bytes((d / "runs.csv").read_bytes())
    assert main(["report", str(copy), "--format", "csv", "--no-plots"]) == 0
    assert sorted(p.name for p in copy.iterdir()) == [
        "agreement.csv", "comparisons.csv", "races.csv", "runs.csv", "table3.csv",
        "viewpoints.csv"]


def test_report_cli_errors(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nope")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["report", str(tmp_path)]) == 2
    assert "no runs.csv" in capsys.readouterr().err
    assert main(["report", str(tmp_path), "--format", "docx"]) == 2
    assert "docx" in capsys.readouterr().err


def test_study_report(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    study = REPO / "tests" / "search" / "synthetic.toml"  # committed: missing is a failure
    assert main(["study", str(study), "--no-progress", "--n-trials", "10"]) == 0
    assert main(["report", "reports/synthetic", "--no-renders"]) == 0
    d = tmp_path / "reports" / "synthetic"
    md = (d / "summary.md").read_text()
    assert "optuna-dashboard sqlite:///reports/synthetic/study.db" in md
    assert "The study recommends" in md
    comps = pd.read_csv(d / "comparisons.csv")
    assert {"grid", "confirm"} <= set(comps["family"])
    # the confirm family is the decision's own comparisons: each confirmed candidate
    # against the baseline, paired on the confirm seeds
    best = json.loads((d / "best.json").read_text())
    confirm = comps[comps["family"] == "confirm"]
    expected = [c["confirm"]["comparison"]["difference"]["estimate"] for c in best["candidates"]
                if c["confirm"].get("comparison")]
    assert len(confirm) == len(expected) >= 1 and set(confirm["test"]) == {"paired"}
    assert np.allclose(sorted(confirm["difference_estimate"]), sorted(expected))
    assert confirm["question"].str.contains("vs the baseline, paper viewpoint").all()
    # The study records the same machine description as a grid, and every table states it.
    machine = json.loads((d / "best.json").read_text())["provenance"]["machine"]
    assert machine == {**machine_info(), "node": machine["node"]}
    text = (f"{machine['node']} ({machine['cpu']}, {machine['machine']}, {os.cpu_count()} "
            f"CPUs, {machine['system']})")
    assert f"machine: {text}" in md and "? CPUs" not in md
    for name in ("viewpoints.csv", "comparisons.csv", "table3.csv", "agreement.csv"):
        table = pd.read_csv(d / name)
        assert set(table["machine"]) == {text} and set(table["budget"]) == {"smoke"}, name
    assert (d / "plots" / "plane.png").exists() and (d / "plots" / "plane.svg").exists()


def test_study_without_confirm_compares_its_top_viewpoints_with_the_paper(tmp_path,
                                                                         monkeypatch):
    monkeypatch.chdir(tmp_path)
    study = REPO / "tests" / "search" / "synthetic.toml"
    assert main(["study", str(study), "--no-progress", "--n-trials", "10", "--confirm", "0"]) == 0
    assert main(["report", "reports/synthetic", "--no-renders"]) == 0
    comps = pd.read_csv(tmp_path / "reports" / "synthetic" / "comparisons.csv")
    study_rows = comps[comps["family"] == "study"]
    assert "confirm" not in set(comps["family"]) and len(study_rows) >= 1
    assert study_rows["question"].str.contains(" vs paper viewpoint ").all()


def test_study_plane_shows_mean_and_uncertainty_and_views_name_the_baseline(tmp_path,
                                                                           monkeypatch):
    from vpopt.report.plane import posterior_surface
    from vpopt.report.plots import plane_figure, view_targets

    monkeypatch.chdir(tmp_path)
    study = REPO / "tests" / "search" / "synthetic.toml"
    assert main(["study", str(study), "--no-progress", "--n-trials", "10"]) == 0
    data = load_report(tmp_path / "reports" / "synthetic")
    a = analyse(data)
    surface = posterior_surface(data, data.runs)
    assert surface is not None and np.nanmin(surface.sd) >= 0
    assert np.nanmax(surface.sd) > np.nanmin(surface.sd)  # far from trials it is unsure
    # A last-bit change of the inputs, as another CPU's code paths give, leaves the drawn
    # surface (and so a committed plot's bytes) alone.
    nudged = data.runs.assign(score=np.nextafter(data.runs["score"].to_numpy(float), 0.0))
    again = posterior_surface(data, nudged)
    for old, new in ((surface.mean, again.mean), (surface.sd, again.sd)):
        assert np.array_equal(old, new, equal_nan=True)
    fig = plane_figure(a, data.provenance, surface, (10.0, 40.0, 1.6))
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(panels) == 2  # posterior mean above, its sd below
    for ax in panels:  # the paper's six are marked on both, evaluated or not
        letters = {t.get_text() for t in ax.texts}
        assert set("abcdef") <= letters
    targets = view_targets(data, a)
    labels = "\n".join(label for label, _ in targets)
    base = data.best["baseline"]["viewpoint"]
    assert "the study's baseline" in labels and "paper's best (Table III)" in labels
    assert "the model's argmax" in labels
    assert any(abs(vp.theta - base["theta"] % 360) < 1e-9 and abs(vp.phi - base["phi"]) < 1e-9
               for _, vp in targets)
    # distinct panels only: the same viewpoint under two names is one panel
    assert len({(round(vp.theta, 6), round(vp.phi, 6)) for _, vp in targets}) == len(targets)


def test_provenance_says_when_runs_mix_numerics():
    from vpopt.report.provenance import from_runs

    runs = runs_table({(0.0, 30.0): -4.0, (45.0, 30.0): -4.2}, seeds=3)
    runs["compute"] = ["cpu/bf16"] * 4 + ["cpu/fp32"] * 2
    prov = from_runs(runs)
    assert prov.compute == {"cpu/bf16": 4, "cpu/fp32": 2}
    lines = dict(prov.lines())
    assert lines["compute"].startswith("cpu/bf16 (4 runs), cpu/fp32 (2 runs): runs computed "
                                       "on machines with different numerics")
    assert "compute cpu/bf16, cpu/fp32" in prov.footer(400)
    # the one machine recorded wrote the file; the stamp under every table must not
    # credit it with every run
    assert prov.stamp().endswith("and machines with other numerics (cpu/bf16, cpu/fp32).")
    runs["compute"] = "cpu/fp32"
    assert dict(from_runs(runs).lines())["compute"] == "cpu/fp32 (6 runs)"
    assert "other numerics" not in from_runs(runs).stamp()
    assert "compute" not in dict(from_runs(runs.drop(columns="compute")).lines())


def test_a_grid_without_paper_viewpoints_does_not_compare_with_the_paper(tmp_path):
    runs = runs_table({(90.0, 12.5): -10.0, (270.0, 12.5): -12.0}, sd=1.0)
    d = tmp_path / "reports" / "t"
    d.mkdir(parents=True)
    runs.to_csv(d / "runs.csv", index=False)
    assert main(["report", str(d), "--no-plots"]) == 0
    summary = (d / "summary.md").read_text()
    assert "## The grid" in summary and "None of the paper's six viewpoints" in summary
    assert "Agreement with the paper" not in summary and "Table III (paper)" not in summary
