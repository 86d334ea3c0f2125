"""The known-truth studies priced on one CPU: their committed runs at this machine's seconds.

``reports/occluded-mf`` (``standard``) and ``reports/occluded-decision-mf`` (``decision``)
were computed on different CPUs, so their ``compute_s`` totals (issue 23's count) mix
machines: ``occluded-decision-mf``'s search ran on the AVX2-only AMD EPYC at about 1,200 s
a run, its race on a Xeon at about 470. This prices each study's runs, counted from its
committed ``runs.csv`` by stage, at seconds measured here side by side in one run:

- a whole ``standard`` run and a whole ``decision`` run at the same view and seed, in two
  processes at once (the way a study runs its seeds), at each of ``--pairs`` of the
  decision study's views (its candidate, its baseline, its map check: a run's seconds
  depend on the view, whose frames the renderer draws); the median of each;
- ``--screen-views`` pixel-probe views of ``occluded-decision-mf``'s screen (its own views
  and seeds), two processes.

It prints the seconds a run and each study's total at them, and the ratio against issue
31's target (1/3). Runs go to a temporary folder: nothing is cached or committed.

    python -P benchmarks/bench_study_price.py            # about 22 min on 2 cores
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import pandas as pd
from joblib import Parallel, delayed

from vpopt.experiment.records import compute_seconds
from vpopt.experiment.runner import cpu_model, run_one
from vpopt.objective.base import RunSpec
from vpopt.objective.budget import get_budget
from vpopt.scene.files import load_scene
from vpopt.scene.viewpoint import Viewpoint
from vpopt.worldmodel.compute import cpu_bf16_unit, resolved

ROOT = Path(__file__).resolve().parents[1] / "reports"
STUDIES = {"occluded-mf": "standard", "occluded-decision-mf": "decision"}
SCREEN = "vpopt.objective.fidelity:pixel_probe"


def seconds(objective: str, budget: str, theta: float, phi: float, seed: int,
            runs_dir: str) -> float:
    """``compute_s`` of one fresh run (``run_one``, as a study computes it)."""
    spec = RunSpec(objective=objective, budget=get_budget(budget),
                   scene=load_scene("occluded-wall"), runs_dir=runs_dir)
    record = run_one(spec, Viewpoint(theta, phi), seed)
    assert not record.get("cached"), "a price needs a computed run"
    return compute_seconds(record)


def measure(views: list[tuple[float, float]], seed: int, n_screen: int
            ) -> dict[str, list[float]]:
    """This machine's seconds: a standard and a decision run side by side at each view,
    then ``n_screen`` screen views."""
    screen = pd.read_csv(ROOT / "occluded-decision-mf" / "screen.csv").head(n_screen)
    out: dict[str, list[float]] = {"standard": [], "decision": []}
    with tempfile.TemporaryDirectory() as d:
        for view in views:
            pair = Parallel(n_jobs=2)(delayed(seconds)("vpopt.objective:evaluate", b, *view,
                                                       seed, d) for b in out)
            for budget, s in zip(out, pair, strict=True):
                out[budget].append(s)
        out["screen"] = Parallel(n_jobs=2)(delayed(seconds)(SCREEN, "decision", r.theta,
                                                            r.phi, int(r.seed), d)
                                           for r in screen.itertuples())
    return out


def priced_views(n: int) -> list[tuple[float, float]]:
    """The decision study's race and check views: candidate, baseline, check (``n``)."""
    runs = pd.read_csv(ROOT / "occluded-decision-mf" / "runs.csv")
    kept = runs[runs["stage"].isin(["confirm", "check"])].drop_duplicates("candidate")
    return [(round(t, 1), round(p, 1)) for t, p in zip(kept.theta, kept.phi, strict=True)][:n]


def study_runs(name: str) -> dict[str, int]:
    """A committed study's runs by kind: ``screen`` views and world-model (``full``) runs."""
    stages = pd.read_csv(ROOT / name / "runs.csv")["stage"].value_counts()
    return {"screen": int(stages.get("screen", 0)),
            "full": int(stages.drop("screen", errors="ignore").sum())}


def table(measured: dict[str, list[float]], views: list[tuple[float, float]],
          wall: float) -> str:
    compute = resolved("auto", "auto")
    price = {k: statistics.median(v) for k, v in measured.items()}
    pairs = "; ".join(f"{t:g}°/{p:g}°: {s:.0f} and {d:.0f}" for (t, p), s, d in
                      zip(views, measured["standard"], measured["decision"], strict=True))
    lines = [f"# The known-truth studies priced on one CPU ({cpu_model()}, bf16 unit "
             f"{cpu_bf16_unit() or 'none'}, cpu/{compute['precision']}, "
             f"{time.strftime('%Y-%m-%d')}, {wall:.0f} s wall)", "",
             f"Seconds a run here (medians): `standard` {price['standard']:.0f}, `decision` "
             f"{price['decision']:.0f} (whole runs, side by side at each view: {pairs}), "
             f"a screen view {price['screen']:.2f} ({len(measured['screen'])} views).", "",
             "| study | budget | screen views | world-model runs | CPU s at these prices |",
             "|---|---|---|---|---|"]
    totals = {}
    for name, budget in STUDIES.items():
        n = study_runs(name)
        totals[name] = n["screen"] * price["screen"] + n["full"] * price[budget]
        lines.append(f"| {name} | {budget} | {n['screen']} | {n['full']} | "
                     f"{totals[name]:,.0f} |")
    ratio = totals["occluded-decision-mf"] / totals["occluded-mf"]
    verdict = "met" if ratio <= 1 / 3 else "not met"
    lines += ["", f"occluded-decision-mf / occluded-mf at one CPU's prices: {ratio:.2f} "
              f"(target <= 0.33: {verdict})"]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--screen-views", type=int, default=16)
    ap.add_argument("--pairs", type=int, default=3, choices=(1, 2, 3),
                    help="views priced: the candidate, the baseline, the map check")
    ap.add_argument("--seed", type=int, default=990_001,
                    help="the whole runs' seed (fresh: not a committed run's)")
    args = ap.parse_args(argv)
    if args.screen_views < 1:
        ap.error(f"--screen-views must be at least 1, got {args.screen_views}")
    t0 = time.perf_counter()
    views = priced_views(args.pairs)
    measured = measure(views, args.seed, args.screen_views)
    print(table(measured, views, time.perf_counter() - t0), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
