"""Does f(theta, phi) tell viewpoints apart at a budget? The signal benchmark.

Runs a set of viewpoints x paired seeds through the real pipeline and prints, per viewpoint,
the mean score [95% interval] and normalised score, then the share of the score's variance
the viewpoint explains (ICC(1) with its interval, ``vpopt.stats.variance``), the F-test p
that all viewpoints are equal, the smallest difference 80% power detects at that seed
count, and seconds per run; for the whole set and for the paper's six alone.

The default set is the paper's six grid points plus three far from them: straight down
(0, 90), grazing from behind the arm (180, 15), and a view where the arm stands in front of
the near-left corner (225, 20). Every one shows the whole workspace (render them with
``vpopt render``).

Resumable across sessions and machines: each finished run's ``result.json`` (small: no
checkpoints) is copied to ``OUT/results/``, which is meant to be committed; a later call
with the same arguments skips every run found there. Runs of one batch go in parallel
(``--n-jobs``); the score does not depend on it (``evaluate`` pins every thread pool).

    python benchmarks/bench_signal.py --name quick --budget quick --seeds 6
    python benchmarks/bench_signal.py --name standard --budget standard --seeds 6 --n-jobs 2
    python benchmarks/bench_signal.py --name quick --report-only      # the tables from OUT only
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from vpopt.experiment.files import seed_list
from vpopt.experiment.runner import run_many
from vpopt.objective.base import RunSpec
from vpopt.objective.budget import Budget, get_budget
from vpopt.objective.cli import parse_overrides
from vpopt.objective.result import RunResult
from vpopt.report.variance import share_of
from vpopt.scene.config import SceneConfig
from vpopt.scene.viewpoint import PAPER_GRID, Viewpoint
from vpopt.stats import mean_interval

PAPER = [(label, float(t), float(p)) for label, t, p in PAPER_GRID]
FAR = [("down", 0.0, 90.0), ("behind", 180.0, 15.0), ("occluded", 225.0, 20.0)]
OBJECTIVE = "vpopt.objective:evaluate"
STATS_SEED = 0  # seeds the bootstrap of the per-viewpoint intervals


def result_name(label: str, seed_index: int) -> str:
    return f"{label}_s{seed_index}.json"


def missing_tasks(out: Path, views: list, seeds: list[int]) -> list[tuple[str, int, Viewpoint,
                                                                          int]]:
    """Seed-major, so an interrupted benchmark has every viewpoint at its first seeds."""
    done = {p.name for p in (out / "results").glob("*.json")}
    return [(label, i, Viewpoint(t, p), seed) for i, seed in enumerate(seeds)
            for label, t, p in views if result_name(label, i) not in done]


def this_machine() -> str:
    model = next((line.split(":", 1)[1].strip() for line in
                  Path("/proc/cpuinfo").read_text().splitlines()
                  if line.startswith("model name")), platform.processor() or "?")
    return f"{platform.machine()} {model}, {os.cpu_count()} cores"


def same_config(old: dict, new: dict) -> bool:
    """Whether ``new`` continues ``old``: equal on every field ``old`` recorded. A field a
    later version added (absent from ``old``) must be at its default, which the preset
    check already guarantees, so it does not split a benchmark in two."""
    if old["root_seed"] != new["root_seed"]:
        return False
    return all(old[part] == {k: new[part].get(k) for k in old[part]}
               for part in ("budget", "scene"))


def run_missing(out: Path, views: list, seeds: list[int], budget: Budget, scene: SceneConfig,
                runs_dir: Path, n_jobs: int) -> None:
    """Run what ``out/results`` lacks, ``n_jobs`` at a time, saving each batch as it ends."""
    todo = missing_tasks(out, views, seeds)
    (out / "results").mkdir(parents=True, exist_ok=True)
    with tqdm(total=len(todo), desc=f"signal [{budget.name}]", unit="run") as bar:
        for i in range(0, len(todo), max(n_jobs, 1)):
            batch = todo[i:i + max(n_jobs, 1)]
            spec = RunSpec(objective=OBJECTIVE, budget=budget, scene=scene,
                           runs_dir=str(runs_dir))
            records = run_many(spec, [(vp, seed) for _, _, vp, seed in batch], n_jobs)
            for (label, idx, _, _), record in zip(batch, records, strict=True):
                record = {k: v for k, v in record.items() if k not in ("checkpoints", "pid")}
                record["label"], record["seed_index"] = label, idx
                path = out / "results" / result_name(label, idx)
                path.write_text(json.dumps(record, indent=1, sort_keys=True, allow_nan=False))
            bar.update(len(batch))


def load_results(out: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((out / "results").glob("*.json"))]


def _share_row(name: str, groups: dict[str, list[float]]) -> dict:
    share = share_of(groups)
    if share is None:
        return {"set": name, "viewpoints": sum(len(v) >= 2 for v in groups.values())}
    return {"set": name, "viewpoints": share["viewpoints"], "seeds": share["seeds"],
            "icc": share["icc"], "icc_low": share["low"], "icc_high": share["high"],
            "f": share["f"], "p": share["p_value"], "within_sd": share["within_sd"],
            "mde_80": share["mde"]}


def run_seconds(record: dict) -> float:
    """A run's cost: its wall seconds, or for a run taken from the run cache (whose wall
    time is the lookup's) the sum of the stage timings it recorded when it was computed."""
    if record.get("cached") and record.get("timings"):
        return float(sum(record["timings"].values()))
    return float(record["wall_s"])


def summarise(results: list[dict]) -> dict:
    """Per-viewpoint rows and the variance share over all and over the paper's six."""
    by_label: dict[str, list[dict]] = {}
    for r in results:
        by_label.setdefault(r["label"], []).append(r)
    rows = []
    for label, runs in by_label.items():
        scores = [r["score"] for r in runs]
        norm = [r["normalised_score"] for r in runs if r["normalised_score"] is not None]
        # Seeded, as the reports' are: the same results give the same table.
        iv = (mean_interval(scores, rng=np.random.default_rng(STATS_SEED))
              if len(scores) >= 2 else None)
        rows.append({
            "label": label, "theta": runs[0]["viewpoint"]["theta"],
            "phi": runs[0]["viewpoint"]["phi"], "n": len(runs), "mean": float(np.mean(scores)),
            "low": iv.low if iv else None, "high": iv.high if iv else None,
            "normalised": float(np.mean(norm)) if norm else None,
            "collapsed": sum(r.get("status") == "collapsed" for r in runs),
            "vae_retries": sum(len((r.get("controller") or {}).get("vae_collapses") or [])
                               for r in runs),
            "seconds": float(np.mean([run_seconds(r) for r in runs])),
        })
    groups = {r["label"]: [x["score"] for x in by_label[r["label"]]] for r in rows}
    paper = {k: v for k, v in groups.items() if k in {lab for lab, _, _ in PAPER}}
    paper_norm = [r["normalised"] for r in rows if r["label"] in paper and r["normalised"]]
    return {"rows": rows, "shares": [_share_row("all", groups), _share_row("paper six", paper)],
            "paper_median_normalised": float(np.median(paper_norm)) if paper_norm else None}


def _f(x: float | None, fmt: str = ".2f") -> str:
    return "n/a" if x is None else format(x, fmt)


def markdown(summary: dict, meta: dict) -> str:
    lines = [f"budget `{meta['budget']['name']}`, scene {meta['scene_note']}, "
             f"{meta['machine']}", "",
             "| viewpoint | θ | φ | n | mean score [95% CI] | normalised | collapsed "
             "(VAE retries) | s/run |", "|---|---|---|---|---|---|---|---|"]
    for r in summary["rows"]:
        lines.append(f"| {r['label']} | {r['theta']:g} | {r['phi']:g} | {r['n']} | "
                     f"{r['mean']:.2f} [{_f(r['low'])}, {_f(r['high'])}] | "
                     f"{_f(r['normalised'])} | {r['collapsed']} ({r['vae_retries']}) | "
                     f"{r['seconds']:.0f} |")
    lines += ["", "| set | viewpoints | seeds | ICC [95% CI] | F | p (all equal) | "
              "seed sd | detectable diff. (80%) |", "|---|---|---|---|---|---|---|---|"]
    for s in summary["shares"]:
        if "icc" not in s:
            lines.append(f"| {s['set']} | {s['viewpoints']} | | not enough runs yet | | | | |")
            continue
        lines.append(f"| {s['set']} | {s['viewpoints']} | {s['seeds']} | {s['icc']:.2f} "
                     f"[{s['icc_low']:.2f}, {s['icc_high']:.2f}] | {s['f']:.2f} | "
                     f"{s['p']:.3g} | {s['within_sd']:.2f} | {s['mde_80']:.2f} |")
    lines += ["", f"median normalised score at the paper's viewpoints: "
              f"{_f(summary['paper_median_normalised'])}"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--name", required=True, help="folder under benchmarks/signal-results/")
    ap.add_argument("--budget", default="quick")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    ap.add_argument("--scene-set", action="append", default=[], metavar="FIELD=VALUE")
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--root-seed", type=int, default=0)
    ap.add_argument("--views", choices=("all", "paper", "far"), default="all")
    ap.add_argument("--n-jobs", type=int, default=2)
    ap.add_argument("--runs-dir", default="runs")
    ap.add_argument("--report-only", action="store_true")
    args = ap.parse_args(argv)
    try:
        budget = get_budget(args.budget, **parse_overrides(args.set, Budget))
        scene = SceneConfig.from_dict(parse_overrides(args.scene_set, SceneConfig))
    except ValueError as exc:
        print(f"signal: {exc}", file=sys.stderr)
        return 2
    views = {"all": PAPER + FAR, "paper": PAPER, "far": FAR}[args.views]
    out = Path(__file__).resolve().parent / "signal-results" / args.name
    out.mkdir(parents=True, exist_ok=True)
    meta_path = out / "config.json"
    meta = {"budget": budget.to_dict(), "scene": scene.to_dict(), "root_seed": args.root_seed,
            "scene_note": ", ".join(args.scene_set) or "paper default"}
    if meta_path.exists() and not same_config(json.loads(meta_path.read_text()), meta):
        print(f"signal: {out} holds runs of another budget/scene/root seed; "
              "use another --name", file=sys.stderr)
        return 2
    if meta_path.exists():
        meta = json.loads(meta_path.read_text())
    if not args.report_only:  # every machine that ran part of it is named in the tables
        meta.setdefault("machines", [])
        if this_machine() not in meta["machines"]:
            meta["machines"].append(this_machine())
    meta_path.write_text(json.dumps(meta, indent=1, sort_keys=True))
    seeds = seed_list(args.root_seed, args.seeds)
    if not args.report_only:
        t0 = time.perf_counter()
        run_missing(out, views, seeds, budget, scene, Path(args.runs_dir), args.n_jobs)
        print(f"ran in {time.perf_counter() - t0:.0f} s")
    results = [RunResult.from_dict(r).to_dict() | {k: r[k] for k in ("label", "wall_s")}
               for r in load_results(out)]
    if not results:
        print("no results yet")
        return 0
    machines = "; ".join(meta.get("machines", [])) or "machine not recorded"
    meta["machine"] = f"{machines}; torch {results[0]['versions'].get('torch')}"
    summary = summarise(results)
    text = markdown(summary, meta)
    (out / "summary.md").write_text(text + "\n")
    (out / "summary.json").write_text(json.dumps(summary, indent=1, allow_nan=False))
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
