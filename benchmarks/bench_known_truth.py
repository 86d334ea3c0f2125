"""The known-truth study's targets, read off the two committed reports (issue 23).

``reports/occluded-standard`` (the plain sphere study), ``reports/occluded-mf`` (the
multi-fidelity one) and ``reports/occluded-decision-mf`` (the multi-fidelity one at the
``decision`` budget, issue 31) answer the same question on ``scenes/occluded-wall.toml``,
where a wall hides targets from a known region. Nothing is computed here: every figure comes
from what ``vpopt report`` wrote (``best.json``, ``known_truth.json``, ``runs.csv``), so
the table is what a reviewer gets from the committed files. Per study:

- the decision (``best.json``'s statement and verdict) and whether the chosen view sees
  every target (ray cast, ``known_truth.json``'s ``recommendation``);
- the worse-region map's coverage of the hidden region, overall and where all four
  targets are hidden (the core, where the construction check measured a gap of 6.9 δ:
  ``reports/occluded-wall-check``), and its false-flag share of the views that see
  every target (targets: coverage >= 0.8, false flags <= 0.05);
- the CPU seconds by stage from ``runs.csv``'s ``compute_s``: each distinct run once (a
  confirm run that repeats a search run is not paid twice), the screen's rows apart;

then the multi-fidelity study's compute over the plain study's, in all and for the stages
that map the sphere (screen, trials and the map checks, :mod:`vpopt.decision.map_checks`,
against the plain study's trials: where the cheap fidelity acts). A study
whose report is not there yet, or has no decision yet, is printed as such.

    python -P benchmarks/bench_known_truth.py     # seconds; writes known-truth-results/
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd

from vpopt.report.provenance import compute_spent

ROOT = Path(__file__).resolve().parents[1]
OUT = Path(__file__).resolve().parent / "known-truth-results"
STUDIES = {"plain": ROOT / "reports" / "occluded-standard",
           "multi-fidelity": ROOT / "reports" / "occluded-mf",
           "multi-fidelity at decision": ROOT / "reports" / "occluded-decision-mf"}
STAGES = ("screen", "search", "confirm", "check")


def stage_seconds(runs: pd.DataFrame) -> dict[str, dict[str, float]]:
    """``{stage: {"runs", "cpu_s"}}`` over distinct runs, by the report's own accounting
    (:func:`vpopt.report.provenance.compute_spent`: a run listed twice counts once, in
    its first row's stage, the search's when the confirm stage reused it)."""
    spent = compute_spent(runs)
    by = spent.get("stages") or {}
    out = {"screen": {"runs": spent.get("screen", 0), "cpu_s": spent.get("screen_s", 0.0)}}
    for stage in STAGES[1:]:
        v = by.get(stage, {"runs": 0, "s": 0.0})
        out[stage] = {"runs": v["runs"], "cpu_s": v["s"]}
    if not by:  # one stage only: all of it is that stage
        only = str(runs.loc[runs["stage"] != "screen", "stage"].iloc[0]) if spent["runs"] else ""
        if only in out:
            out[only] = {"runs": spent["runs"], "cpu_s": spent["runs_s"]}
    return out


def read_study(folder: Path) -> dict[str, Any]:
    """One study's figures, or ``{"missing": why}``."""
    best, truth, runs = (folder / n for n in ("best.json", "known_truth.json", "runs.csv"))
    if not runs.exists():
        return {"missing": f"no {runs.relative_to(ROOT)} (the study has not been reported)"}
    stages = stage_seconds(pd.read_csv(runs))
    out: dict[str, Any] = {"stages": stages,
                           "total_cpu_s": sum(s["cpu_s"] for s in stages.values()),
                           "search_cpu_s": sum(stages[k]["cpu_s"]
                                               for k in ("screen", "search", "check"))}
    rec = json.loads(best.read_text()).get("recommendation") if best.exists() else None
    out["decision"] = None if rec is None else {
        "statement": rec.get("statement"), "verdict": rec.get("verdict"),
        "viewpoint": rec.get("viewpoint")}
    if truth.exists():
        t = json.loads(truth.read_text())
        seen = t.get("recommendation") or {}
        out["truth"] = {"coverage": t["coverage_of_hidden"],
                        "coverage_all_hidden": _all_hidden(t),
                        "false_flags": t["false_flag_share_of_clear"],
                        "hidden_share": t["hidden_share"],
                        "chosen_hides": seen.get("targets_hidden_by_obstacles")}
    return out


def _all_hidden(truth: dict[str, Any]) -> float | None:
    by = truth.get("coverage_by_targets_hidden") or {}
    return by[max(by, key=int)] if by else None


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f}%"


def table(results: dict[str, dict[str, Any]]) -> str:
    lines = ["| study | decision | chosen view sees every target | coverage of the core, "
             "all 4 hidden (of the whole hidden region) | false flags | screen | search | "
             "confirm | map checks | CPU s in all |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in results.items():
        if "missing" in r:
            lines.append(f"| {name} | {r['missing']} |" + " – |" * 8)
            continue
        d, t, s = r["decision"], r.get("truth", {}), r["stages"]
        said = "not decided yet" if d is None else d["statement"]
        hides = t.get("chosen_hides")
        sees = "–" if hides is None else ("yes" if not hides else f"no: {', '.join(hides)}")
        cells = [f"{s[k]['runs']} runs, {s[k]['cpu_s']:,.0f} s" for k in STAGES]
        lines.append(f"| {name} | {said} | {sees} | {_pct(t.get('coverage_all_hidden'))} "
                     f"({_pct(t.get('coverage'))}) | {_pct(t.get('false_flags'))} | "
                     + " | ".join(cells) + f" | {r['total_cpu_s']:,.0f} |")
    return "\n".join(lines)


def ratios(results: dict[str, dict[str, Any]]) -> dict[str, float] | None:
    """The multi-fidelity study's CPU seconds over the plain study's (target: <= 1/3)."""
    plain, mf = results["plain"], results["multi-fidelity"]
    if "missing" in plain or "missing" in mf or not plain["total_cpu_s"]:
        return None
    return {"total": mf["total_cpu_s"] / plain["total_cpu_s"],
            "search": mf["search_cpu_s"] / plain["search_cpu_s"],
            "confirm": (mf["stages"]["confirm"]["cpu_s"] / plain["stages"]["confirm"]["cpu_s"]
                        if plain["stages"]["confirm"]["cpu_s"] else float("nan"))}


def floor_statement(ratio: dict[str, float]) -> str:
    """What bounds the total ratio: the cheap rungs act on the mapping stages only.

    The races are the same rule at the same rung on both sides; their size is set by the
    seed noise and by how close the raced pair is, not by the fidelities. So the total
    ratio can reach 1/3 only if the mapping stages' ratio is well below it."""
    if ratio["search"] > 1 / 3:
        return (f"the mapping stages' ratio, {ratio['search']:.2f}, is already above 1/3, "
                "and the races (ratio "
                f"{ratio['confirm']:.2f}) do not depend on the fidelities: the target on "
                "totals is out of reach for these two studies")
    return "the mapping stages alone meet 1/3"


def run_counts(results: dict[str, dict[str, Any]]) -> dict[str, float] | None:
    """The same ratios in decision-rung runs (search, confirm, checks; the screen is
    apart), which the load on the cores does not change as it changes ``compute_s``."""
    plain, mf = results["plain"], results["multi-fidelity"]
    if "missing" in plain or "missing" in mf:
        return None
    n = {k: {s: r["stages"][s]["runs"] for s in STAGES[1:]} for k, r in
         (("plain", plain), ("mf", mf))}
    mapping = {k: v["search"] + v["check"] for k, v in n.items()}
    return {"plain_runs": sum(n["plain"].values()), "mf_runs": sum(n["mf"].values()),
            "total": sum(n["mf"].values()) / sum(n["plain"].values()),
            "search": mapping["mf"] / mapping["plain"]}


def decision_ratio(results: dict[str, dict[str, Any]]) -> str | None:
    """The study at ``decision`` against ``occluded-mf`` (issue 31's target: <= 1/3 of
    its CPU seconds, screen included), or ``None`` while either is missing."""
    mf, dec = results["multi-fidelity"], results["multi-fidelity at decision"]
    if "missing" in mf or "missing" in dec or dec["decision"] is None:
        return None
    r = dec["total_cpu_s"] / mf["total_cpu_s"]
    runs = [sum(v["runs"] for k, v in x["stages"].items() if k != "screen") for x in (dec, mf)]
    return (f"multi-fidelity at decision / multi-fidelity at standard CPU seconds: {r:.2f} "
            f"({dec['total_cpu_s']:,.0f} against {mf['total_cpu_s']:,.0f}; target <= 0.33: "
            f"{'met' if r <= 1 / 3 else 'not met'}, as counted on the CPUs each run was "
            f"computed on); world-model runs {runs[0]} against {runs[1]} "
            f"({runs[0] / runs[1]:.2f}); both studies at one CPU's measured prices: "
            "python -P benchmarks/bench_study_price.py")


def main() -> None:
    results = {name: read_study(folder) for name, folder in STUDIES.items()}
    text = table(results)
    ratio = ratios(results)
    if ratio is not None:
        text += (f"\n\nmulti-fidelity / plain CPU seconds: {ratio['total']:.2f} in all "
                 f"(target <= 0.33), {ratio['search']:.2f} for the search stages "
                 "(screen + trials + map checks against trials: what maps the region), "
                 f"{ratio['confirm']:.2f} for the races; {floor_statement(ratio)}")
    counts = run_counts(results)
    if counts is not None:
        text += (f"\n\ndecision-rung runs: {counts['mf_runs']} against {counts['plain_runs']}, "
                 f"{counts['total']:.2f} in all, {counts['search']:.2f} for the mapping "
                 "stages (the screen's pixel-probe runs apart)")
    at_decision = decision_ratio(results)
    if at_decision is not None:
        text += "\n\n" + at_decision
    print(text)
    OUT.mkdir(exist_ok=True)
    (OUT / "known-truth.md").write_text(text + "\n")
    (OUT / "known-truth.json").write_text(
        json.dumps({"studies": results, "ratio": ratio, "runs": counts}, indent=2) + "\n")


if __name__ == "__main__":
    main()
