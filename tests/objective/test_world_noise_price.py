"""A world-model budget's price from the committed world-noise cells
(``benchmarks/world_noise_tables.py``, ``bench_world_noise.derive_cells``): seconds in pairs
run side by side, retried VAE attempts charged, cells derived only where they are the same
computation, and the committed prices the docs report (AMD EPYC, docs/fidelity.md)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from vpopt.objective import noise_split as ns

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
CELLS = BENCH / "fidelity-results" / "world-noise"
EPYC = CELLS / "amd-epyc"


@pytest.fixture(scope="module")
def tables(benchmark_module):
    return benchmark_module("world_noise_tables")


@pytest.fixture(scope="module")
def bench(benchmark_module):
    return benchmark_module("bench_world_noise")


@pytest.fixture(scope="module")
def bench_nested(benchmark_module):
    return benchmark_module("bench_nested")


def _cell(view, seed, when, cpu, wall=None, failed=0, kept=None):
    wall = cpu if wall is None else wall
    return {"view": view, "seed": seed, "when": when, "cpu_seconds": cpu,
            "wall_seconds": wall, "cached": False, "collapses": failed,
            "timings": {"vae": (wall if kept is None else kept) / 2,
                        "rest": (wall if kept is None else kept) / 2}}


def test_seconds_are_compared_only_in_pairs_run_side_by_side(tables):
    ref = [_cell("a", 1, "2026-12-21 05:00", 100.0),   # another session: no pair
           _cell("a", 1, "2026-12-21 09:00", 200.0), _cell("b", 1, "2026-12-21 09:10", 180.0)]
    mine = [_cell("a", 1, "2026-12-21 09:05", 300.0), _cell("b", 1, "2026-12-21 09:20", 270.0),
            _cell("c", 1, "2026-12-21 09:30", 999.0)]  # no reference cell at c
    assert tables.seconds_ratio(mine, ref) == (285.0 / 190.0, 2)
    assert tables.seconds_ratio(mine[2:], ref)[1] == 0
    retried = [_cell("a", 1, "2026-12-21 09:05", 900.0, failed=2, kept=300.0)]
    assert tables.seconds_ratio(retried, ref)[1] == 0  # charged by the surcharge instead


def test_retried_attempts_are_charged_from_the_wall_time_they_took(tables):
    plain = _cell("a", 1, "2026-12-21 09:00", 200.0)
    # 600 wall s, 200 of them the kept attempt's stages: two thirds of its CPU were retries
    retried = _cell("b", 1, "2026-12-21 09:00", 540.0, wall=600.0, failed=2, kept=200.0)
    assert tables.retry_cpu_seconds(plain) == 0.0
    assert tables.retry_cpu_seconds(retried) == pytest.approx(360.0)
    assert tables.attempts_surcharge([plain, retried]) == pytest.approx(740.0 / 380.0)
    assert tables.attempts_surcharge([plain]) == 1.0


def test_the_committed_prices_charge_the_retries(tables):
    """EPYC, 8 views x 3 world models at G = 0: decision-probe6 (the decision preset) at a
    fifth of standard's price, its interval below a half; the rule with 3 attempts, whose
    one image-blind world model stayed, not cheaper than standard."""
    _, rows = tables.budget_rows(EPYC, ["standard", "decision-noprobe", "decision-probe",
                                        "decision-probe6"], 3, np.random.default_rng(0),
                                 n_boot=2000)
    by = {r["budget"]: r for r in rows}
    assert by["decision-noprobe"]["pairs"] == 23  # steep s2 retried: no pair
    assert round(by["decision-probe"]["paired_ratio"], 2) == 1.21
    assert round(by["decision-probe"]["surcharge"], 2) == 1.11  # steep s2's 934 CPU s
    assert round(by["decision-probe"]["price"], 2) == 1.46
    six = by["decision-probe6"]
    assert (round(six["s2"], 2), round(six["price"], 2)) == (0.62, 0.20)
    assert six["price_ci"][1] <= 0.5 and six["price"] <= 1 / 3  # issue 31's target
    assert six["collapses"] == 2 and six["probe_misses"] == 1


def test_decisions_cells_are_decision_probe6s_under_the_pixel_reference(tmp_path, bench):
    """decision (the pixel reference) trained decision-probe6's VAEs at all 24 EPYC cells:
    23 passed at or above 0.6 (the reference never ran); steep s2's one miss (0.42) stays
    a miss where its frames' pixels read the corner at 1.0. A cell with a miss is never
    derived without that check. The extra views' 12 cells (ICC over 12 views) were
    computed under decision itself."""
    design = {v[0] for v in ns.DESIGN_VIEWS}
    every = sorted((EPYC / "decision").glob("*.json"))
    cells = [p for p in every if p.stem.rsplit("_", 1)[0] in design]
    assert len(cells) == 24 and len(every) == 36
    for p in sorted(set(every) - set(cells)):
        extra = json.loads(p.read_text())
        assert "derived_from" not in extra and extra["status"] == "ok"
        assert extra["budget"]["probe_reference"] == "pixels"
    for p in cells:
        mine = json.loads(p.read_text())
        source = json.loads((EPYC / "decision-probe6" / p.name).read_text())
        assert mine["derived_from"] == f"decision-probe6/{p.name}"
        assert mine["score"] == source["score"]
        assert mine["budget"]["probe_reference"] == "pixels"
        check = mine.get("pixel_check")
        assert (check is not None) == (source["probe_misses"] > 0)
    steep = json.loads((EPYC / "decision" / "steep_s2.json").read_text())["pixel_check"]
    assert steep["missed_corner_accuracy"] < 0.6 * steep["pixel_corner_accuracy"]
    shutil.copytree(EPYC / "decision-probe6", tmp_path / "decision-probe6")
    assert bench.derive_cells(tmp_path, "decision", "decision-probe6") == 23  # not steep s2


@pytest.mark.parametrize("pixels, derived", [(1.0, True), (0.5, False), (None, False)])
def test_a_miss_is_derived_across_references_only_where_the_pixels_keep_it_a_miss(
        tmp_path, bench, pixels, derived):
    """steep s2's recorded miss (0.42) under decision-probe6: with its frames' pixel
    accuracy recorded as run_cell records it, decision derives the cell where 0.42 is
    still below 0.6 x pixels (1.0), not where the pixels would have excused it (0.5:
    0.42 >= 0.3, so decision stopped at that attempt) nor where they were never read."""
    source = json.loads((EPYC / "decision-probe6" / "steep_s2.json").read_text())
    assert source["probe_misses"] == 1
    reading = bench.miss_readings(
        [{"corner_accuracy": 0.42, **({"pixel_corner_accuracy": pixels} if pixels else {})}])
    assert reading["probe_misses"] == 1 and reading["miss_accuracies"] == [0.42]
    (tmp_path / "decision-probe6").mkdir()
    (tmp_path / "decision-probe6" / "steep_s2.json").write_text(
        json.dumps({**source, **reading}))
    assert bench.derive_cells(tmp_path, "decision", "decision-probe6") == int(derived)
    # the other way round, decision-probe6 from decision: a pass recorded without its
    # accuracy may have been a pixel-excused one that decision-probe6 refuses
    assert not bench.same_attempts({**source, **reading}, bench.budget_for("decision-probe6"),
                                   bench.budget_for("decision"))


def test_derived_cells_are_the_sources_own_and_exhausted_ones_are_left(tmp_path, bench):
    shutil.copytree(EPYC / "decision-probe", tmp_path / "decision-probe")
    assert bench.derive_cells(tmp_path, "decision-probe6", "decision-probe") == 23
    derived = sorted((tmp_path / "decision-probe6").glob("*.json"))
    assert "steep_s2.json" not in {p.name for p in derived}  # 3 attempts failed: computed
    for p in derived:
        mine, source = json.loads(p.read_text()), json.loads(
            (EPYC / "decision-probe" / p.name).read_text())
        assert mine["score"] == source["score"] and mine["budget"]["vae_attempts"] == 6
        assert mine["derived_from"] == f"decision-probe/{p.name}"
    assert bench.derive_cells(tmp_path, "decision-probe6", "decision-probe") == 0  # kept
    with pytest.raises(SystemExit, match="probe_min_accuracy"):
        bench.derive_cells(tmp_path, "decision-probe", "decision-noprobe")


def test_the_committed_derived_cells_match_the_computed_ones():
    """decision-probe6's steep s0 and s1 were computed, not derived: bit for bit the
    scores of decision-probe's, as derive_cells assumes of every cell it takes."""
    for name in ("steep_s0.json", "steep_s1.json"):
        six = json.loads((EPYC / "decision-probe6" / name).read_text())
        assert "derived_from" not in six
        assert six["score"] == json.loads((EPYC / "decision-probe" / name).read_text())["score"]
    derived = [json.loads(p.read_text()) for p in (EPYC / "decision-probe6").glob("*.json")]
    assert len(derived) == 24 and sum("derived_from" in c for c in derived) == 21


def test_the_xeon_cells_price_decision_at_two_world_models_a_view(tables):
    """Intel Xeon with AMX, 8 views x s0, s1 at G = 0 (docs/fidelity.md): decision's
    second definition (decision-probe6, the absolute probe threshold): within-view variance
    about a quarter of standard's there too, one VAE retried (hidden s0, whose probe read
    the corner at 0.496), and the ramp's price charged its 5 collapsed attempts."""
    xeon = CELLS / "intel-xeon-processor"
    _, rows = tables.budget_rows(xeon, ["standard", "decision-ramp", "decision-probe6"], 2,
                                 np.random.default_rng(0), n_boot=2000)
    by = {r["budget"]: r for r in rows}
    assert (round(by["standard"]["s2"], 2), round(by["decision-probe6"]["s2"], 2)) == (4.08, 1.06)
    assert by["decision-probe6"]["probe_misses"] == 1 and by["decision-ramp"]["collapses"] == 5
    assert by["decision-probe6"]["pairs"] >= 2  # s2 cells run side by side with standard's
    assert by["decision-ramp"]["surcharge"] > 1.1


def test_the_confirmation_reads_whole_runs_of_both_budgets(bench_nested):
    text, result = bench_nested.confirm_table("decision-probe6", "standard", 2, n_boot=500)
    rows = {r["generations"]: r for r in result["rows"]}
    assert set(rows) == set(bench_nested.GENERATIONS)
    for r in rows.values():
        assert r["ci"][0] <= r["ratio"] <= r["ci"][1] and r["s2"] > 0 and r["s2_ref"] > 0
    assert "| 60 |" in text and set(result["view_means"]) == {"decision-probe6", "standard"}


def test_a_cell_of_a_redefined_preset_is_refused_not_reused(tmp_path, tables):
    """A cell computed with other numbers under a preset's name stops the benchmark; one
    with the same numbers under another name (a promoted candidate) is this budget's; a
    nested cell from before cells recorded their budget is its folder's."""
    from vpopt.objective.budget import get_budget

    decision = get_budget("decision")
    old = tmp_path / "old.json"
    old.write_text(json.dumps({"budget": get_budget("decision", probe_reference="none")
                               .to_dict()}))
    with pytest.raises(SystemExit, match="computed with another 'decision' budget"):
        tables.finished(old, decision)
    promoted = tmp_path / "promoted.json"
    promoted.write_text(json.dumps({"budget": {**decision.to_dict(), "name": "x"}}))
    unrecorded = tmp_path / "unrecorded.json"
    unrecorded.write_text(json.dumps({"score": -6.0}))
    assert tables.finished(promoted, decision) and tables.finished(unrecorded, decision)
    assert not tables.finished(tmp_path / "absent.json", decision)


def test_a_cpu_with_narrower_kernels_gets_its_own_folder(bench):
    """The AVX2-only AMD EPYC and the AVX-512 BF16 one share a model name; their cells do
    not share a folder (other VAE kernels, fp32 encoding against bf16)."""
    assert bench.cpu_folder("AMD EPYC") == "amd-epyc"
    xeon = "Intel(R) Xeon(R) Processor"
    assert bench.cpu_folder(xeon, "AVX512", "amx_bf16") == "intel-xeon-processor"
    assert bench.cpu_folder(xeon, "AVX512", "avx512_bf16") == \
        "intel-xeon-processor-avx512-bf16"  # a Xeon without AMX: not the AMX Xeon's cells
    assert bench.cpu_folder("AMD EPYC", "AVX2", "") == "amd-epyc-avx2"
    assert bench.cpu_folder("AMD EPYC", "AVX512", "") == "amd-epyc-nobf16"
    assert bench.cpu_folder("Other CPU", "AVX512", "amx_bf16") == "other-cpu"
