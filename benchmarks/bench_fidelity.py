"""The fidelity ladder benchmark: cost, seed noise and agreement with ``standard`` per rung.

For each chosen rung (``vpopt.objective.fidelity.LADDER``):

- seconds per run with 1 and with 2 processes, side by side in one invocation
  (``--timing``: the pixel probe's screen of ``--timing-views`` views with ``n_jobs`` 1
  then 2; a world-model rung's first run alone, the rest two at a time);
- seed sd and ICC [95% CI] over ``SPAN`` (the paper's six, steep, grazing, behind the
  arm, and the occluded scene's hidden and clear regions) at ``--seeds`` seeds;
- the Spearman of its view means with ``standard``'s over the committed standard runs
  (``reports/sphere-standard`` and ``reports/table3-standard``: 33 views, 130 runs) with a
  bootstrap interval, p, and the ceiling ``standard``'s own noise sets
  (``vpopt.objective.fidelity_stats``). The reward-model controller is also read off the
  committed runs' own records (``controller.init.totals``: the same world models). A
  world-model rung's own runs at the committed views use fresh seeds (``FRESH_ROOT_SEED``)
  so that they train world models no committed run trained.

Resumable: one small JSON per finished (rung, view, seed) under
``benchmarks/fidelity-results/<rung>/<set>/``; the same command continues where it
stopped. ``--report-only`` rebuilds the table from what is there.

    python benchmarks/bench_fidelity.py --rungs pixel_probe --seeds 6 --timing
    python benchmarks/bench_fidelity.py --rungs reward_model,latent_probe --seeds 2 \\
        --views a,f,hidden,clear

The nested design of docs/fidelity.md ("Where standard's noise comes from") is
``benchmarks/bench_nested.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from vpopt.experiment.files import seed_list
from vpopt.experiment.runner import cpu_model, iter_runs
from vpopt.objective import fidelity_stats as fs
from vpopt.objective.base import RunSpec
from vpopt.objective.fidelity import LADDER, rung
from vpopt.scene.config import SceneConfig
from vpopt.scene.files import load_scene
from vpopt.scene.viewpoint import Viewpoint

ROOT = Path(__file__).resolve().parents[1]
OUT = Path(__file__).resolve().parent / "fidelity-results"
COMMITTED_CSV = [ROOT / "reports" / "sphere-standard" / "runs.csv",
                 ROOT / "reports" / "table3-standard" / "runs.csv"]
COMMITTED_RUNS = ROOT / "reports" / "standard-runs"
#: (label, scene, pan, tilt)
SPAN = [("a", "paper", 0, 30), ("b", "paper", 45, 30), ("c", "paper", 90, 30),
        ("d", "paper", 0, 45), ("e", "paper", 45, 45), ("f", "paper", 90, 45),
        ("steep", "paper", 0, 80), ("grazing", "paper", 45, 12),
        ("behind", "paper", 180, 15), ("hidden", "occluded", 270, 15),
        ("clear", "occluded", 90, 15)]


def scene_of(name: str) -> SceneConfig:
    return SceneConfig() if name == "paper" else load_scene(name)


def view_key(theta: float, phi: float) -> str:
    return f"t{theta:.3f}_p{phi:.3f}"


def committed_runs() -> pd.DataFrame:
    """The committed standard runs, one row per run (deduplicated by cache key), with
    the reward-model start and the pipeline's latent probe read off each result.json."""
    runs = pd.concat([pd.read_csv(p) for p in COMMITTED_CSV]).drop_duplicates("cache_key")
    extra = []
    for key in runs["cache_key"]:
        text = (COMMITTED_RUNS / key / "result.json").read_text().split("\n", 1)[1]
        result = json.loads(text)
        init = (result.get("controller") or {}).get("init") or {}
        extra.append({"reward_model": max(init["totals"]) if init.get("totals") else np.nan,
                      "corner_accuracy": result["probe"].get("corner_accuracy", np.nan)})
    runs = runs.reset_index(drop=True).join(pd.DataFrame(extra))
    runs["view"] = [view_key(t, p) for t, p in zip(runs["theta"], runs["phi"], strict=True)]
    return runs


#: root seed of a world-model rung's runs at the committed views. Those runs must train
#: world models that no committed `standard` run trained: with the committed runs' own
#: seeds (root 0) a rung would rebuild the same data and VAE, and its Spearman with
#: `standard` would measure their shared world-model noise, not agreement on the view.
#: 7 is no study's root seed (studies/*.toml use 0, 1, 2 and 23).
FRESH_ROOT_SEED = 7


def committed_set_name(rung_name: str) -> str:
    """Where a rung's runs at the committed views are stored: ``committed`` for the pixel
    probe (the committed runs' own seeds: it trains no world model), ``committed-fresh``
    for a world-model rung (:data:`FRESH_ROOT_SEED`)."""
    return "committed" if rung(rung_name).fidelity == "pixel" else "committed-fresh"


def committed_seed_list(rung_name: str, n: int, committed: pd.DataFrame) -> list[int]:
    """The ``n`` seeds of a rung's runs at the committed views; a world-model rung's are
    checked against every committed run's seed."""
    if committed_set_name(rung_name) == "committed":
        return seed_list(0, n)
    seeds = seed_list(FRESH_ROOT_SEED, n)
    shared = set(seeds) & set(committed["seed"].astype(int))
    if shared:
        raise SystemExit(f"fresh seeds {sorted(shared)} are a committed run's: pick another "
                         "FRESH_ROOT_SEED")
    return seeds


def tasks_for(rung_name: str, views: list, seeds: list[int], committed_seeds: int) -> list:
    """``(set, label, scene, viewpoint, seed_index, seed)`` still missing, seed-major."""
    out = [("span", lab, sc, Viewpoint(t, p), i, s) for i, s in enumerate(seeds)
           for lab, sc, t, p in views]
    committed = committed_runs()
    views33 = committed.drop_duplicates("view")
    set_name = committed_set_name(rung_name)
    seeds33 = committed_seed_list(rung_name, committed_seeds, committed)
    out += [(set_name, v, "paper", Viewpoint(t, p), i, s) for i, s in enumerate(seeds33)
            for v, t, p in zip(views33["view"], views33["theta"], views33["phi"], strict=True)]
    return [t for t in out if not result_path(rung_name, t[0], t[1], t[4]).exists()]


def result_path(rung_name: str, set_name: str, label: str, seed_index: int) -> Path:
    return OUT / rung_name / set_name / f"{label}_s{seed_index}.json"


def run_rung(rung_name: str, tasks: list, n_jobs: int, runs_dir: Path) -> None:
    """Run ``tasks`` of one rung, saving each as it completes. A world-model rung's
    first run goes alone (its 1-process timing), the rest ``n_jobs`` at a time."""
    objective = rung(rung_name)
    alone = 1 if objective.fidelity != "pixel" else 0  # runs still to go alone
    with tqdm(total=len(tasks), desc=rung_name, unit="run") as bar:
        for scene_name in dict.fromkeys(t[2] for t in tasks):
            todo = [t for t in tasks if t[2] == scene_name]
            spec = RunSpec(objective=objective.name, scene=scene_of(scene_name),
                           budget=objective.budget_for(RunSpec()), runs_dir=str(runs_dir))
            first, alone = min(alone, len(todo)), alone - min(alone, len(todo))
            for part, jobs in ((todo[:first], 1), (todo[first:], n_jobs)):
                for idx, record, err in iter_runs(spec, [(t[3], t[5]) for t in part], jobs):
                    bar.update(1)
                    if err:
                        tqdm.write(f"{rung_name} {part[idx][1]} seed {part[idx][5]}: {err}")
                        continue
                    set_name, label, _, vp, si, seed = part[idx]
                    row = {"rung": rung_name, "version": objective.version,
                           "set": set_name, "label": label,
                           "scene": scene_name, "theta": vp.theta, "phi": vp.phi,
                           "seed_index": si, "seed": seed, "score": record["score"],
                           "status": record["status"], "wall_s": record["wall_s"],
                           "cost_s": float(record["wall_s"] if objective.fidelity == "pixel"
                                           else sum(record["timings"].values())),
                           "processes": min(jobs, len(part)), "cached": record["cached"],
                           "compute": record.get("compute"), "probe": record.get("probe")}
                    path = result_path(rung_name, set_name, label, si)
                    path.parent.mkdir(parents=True, exist_ok=True)
                    path.write_text(json.dumps(row, indent=1, sort_keys=True, default=str))


def fibonacci_views(n: int) -> list[Viewpoint]:
    """``n`` views spread evenly over the upper hemisphere (tilt 10-85)."""
    i = np.arange(n) + 0.5
    phi = np.degrees(np.arcsin(np.sin(np.radians(10)) + (np.sin(np.radians(85))
                                                         - np.sin(np.radians(10))) * i / n))
    theta = (i * 137.50776405) % 360.0
    return [Viewpoint(float(t), float(p)) for t, p in zip(theta, phi, strict=True)]


def pixel_timing(n_views: int, seed: int = 0, processes: tuple[int, ...] = (1, 2)
                 ) -> dict:
    """The pixel probe's screen of ``n_views`` views with 1 and 2 processes (fresh
    simulation each); seconds per view and the 500-view extrapolation."""
    from vpopt.objective.pixel_probe import pixel_probe_details, simulate_rollouts

    views, out = fibonacci_views(n_views), {"views": n_views}
    for jobs in processes:
        simulate_rollouts.cache_clear()
        start, load = time.perf_counter(), os.getloadavg()[0]
        with tqdm(total=n_views, desc=f"screen n_jobs={jobs}", unit="view") as bar:
            rows = pixel_probe_details(SceneConfig(), views, seed, n_jobs=jobs,
                                       progress=bar.update)
        wall = time.perf_counter() - start
        cpu_view = float(np.mean([r["cpu_s"] for r in rows]))
        out[f"wall_{jobs}"], out[f"per_view_{jobs}"] = wall, wall / n_views
        out[f"views_500_s_{jobs}"] = 500 * wall / n_views
        out[f"load_before_{jobs}"], out[f"load_after_{jobs}"] = load, os.getloadavg()[0]
        # CPU seconds: what an otherwise idle 2-core machine would take, 2 processes
        out[f"cpu_per_view_{jobs}"], out["simulate_cpu"] = cpu_view, rows[0]["simulate_cpu_s"]
        out["cpu_per_view"] = cpu_view
        out["idle_500_s_2"] = (500 * cpu_view + 2 * rows[0]["simulate_cpu_s"]) / 2
        pd.DataFrame({"theta": [v.theta for v in views], "phi": [v.phi for v in views],
                      "score": [r["score"] for r in rows], "r2": [r["r2"] for r in rows]}
                     ).to_csv(OUT / f"screen-{n_views}-n{jobs}.csv", index=False)
    out["cpu"], out["when"], out["seed"] = cpu_model(), time.strftime("%Y-%m-%d %H:%M"), seed
    return out


def load_rows(rung_name: str) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((OUT / rung_name).glob("*/*.json"))]


def _groups(rows: list[dict], set_name: str, key: str = "label") -> dict[str, list[float]]:
    groups: dict[str, list[float]] = {}
    for r in rows:
        if r["set"] == set_name:
            groups.setdefault(r[key] if key == "label" else view_key(r["theta"], r["phi"]),
                              []).append(r["score"])
    return groups


def summary_row(name: str, rows: list[dict], standard: dict, committed: dict | None) -> dict:
    """One rung's line: costs, spread over SPAN and over the committed views, agreement."""
    row: dict = {"rung": name}
    for jobs in (1, 2):
        costs = [r["cost_s"] for r in rows if r["processes"] == jobs and not r["cached"]]
        row[f"cost_{jobs}"] = float(np.median(costs)) if costs else None
    row["span"] = fs.spread(_groups(rows, "span"))
    if committed is None:  # a rung's own runs at the committed views
        committed = _groups(rows, committed_set_name(name), "view")
    row["committed_spread"] = fs.spread(committed)
    means = {k: float(np.mean(v)) for k, v in committed.items() if v}
    row["agreement"] = fs.agreement(means, standard) if len(means) >= 3 else None
    return row


def _fmt(x: float | None, f: str = ".2f") -> str:
    return "n/a" if x is None else format(x, f)


def markdown(rows: list[dict]) -> str:
    lines = ["| rung | s/run, 1 process | s/run, 2 processes | seed sd (span) | "
             "ICC [95% CI] (span) | ICC (33 committed views) | Spearman with standard "
             "[95% CI], p | ceiling (Spearman / Pearson) |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        s, c, a = r["span"], r["committed_spread"], r["agreement"]
        span = "n/a | n/a" if not s else (
            f"{_fmt(s['seed_sd'], '.3g')} | {s['icc']:.2f} [{s['icc_low']:.2f}, "
            f"{s['icc_high']:.2f}] ({s['views']} views, {s['runs']} runs)")
        com = f"{c['icc']:.2f} ({c['runs']} runs)" if c else "n/a"
        agr = (f"{a['spearman']:.2f} [{a['low']:.2f}, {a['high']:.2f}], p = {a['p']:.2g} "
               f"({a['views']} views)") if a else "n/a"
        ceil = (f"{a['ceiling']['spearman']:.2f} / {a['ceiling']['pearson']:.2f}"
                if a else "n/a")
        lines.append(f"| {r['rung']} | {_fmt(r['cost_1'], '.1f')} | {_fmt(r['cost_2'], '.1f')}"
                     f" | {span} | {com} | {agr} | {ceil} |")
    return "\n".join(lines)


def report(rung_names: list[str]) -> str:
    """The table over every rung with results, plus the committed-run readings."""
    runs = committed_runs()
    standard = runs.groupby("view")["score"].apply(list).to_dict()
    rows = [summary_row(n, load_rows(n), standard, None) for n in rung_names if load_rows(n)]
    for col, label in (("reward_model", "reward_model (committed runs' records)"),
                       ("corner_accuracy", "pipeline's latent corner probe (committed)")):
        groups = runs.dropna(subset=[col]).groupby("view")[col].apply(list).to_dict()
        rows.append(summary_row(label, [], standard, groups))
    std = {"rung": "standard (committed)", "cost_1": None, "cost_2": 293.0, "span": None,
           "committed_spread": fs.spread(standard), "agreement": None}
    rows.append(std)
    (OUT / "summary.json").write_text(json.dumps(rows, indent=1, default=str))
    timing = OUT / "timing.json"
    text = markdown(rows)
    for path in sorted(OUT.glob("screen-*.json")):
        t = json.loads(path.read_text())
        text += (f"\n\npixel-probe screen of {t['views']} views with 2 processes "
                 f"({t['cpu']}, {t['when']}, load {t['load_before_2']:.1f}): "
                 f"{t['wall_2']:.0f} s; {t['cpu_per_view']:.2f} CPU s a view, so "
                 f"{t['idle_500_s_2']:.0f} s for 500 on an idle 2-core machine")
    if timing.exists():
        t = json.loads(timing.read_text())
        text += (f"\n\npixel-probe screen, {t['views']} views ({t['cpu']}, {t['when']}, "
                 f"load {t['load_before_1']:.1f}): {t['per_view_1']:.2f} s/view with 1 "
                 f"process, {t['per_view_2']:.2f} with 2; 500 views: "
                 f"{t['views_500_s_1']:.0f} s and {t['views_500_s_2']:.0f} s; "
                 f"{t['cpu_per_view']:.2f} CPU s a view")
    (OUT / "summary.md").write_text(text + "\n")
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rungs", default="pixel_probe", help=f"comma list of {', '.join(LADDER)}")
    ap.add_argument("--seeds", type=int, default=6, help="seeds per SPAN view")
    ap.add_argument("--views", default="", help="comma list of SPAN labels (default: all)")
    ap.add_argument("--committed-seeds", type=int, default=4,
                    help="pixel-probe seeds per committed view (33 views)")
    ap.add_argument("--committed-world-seeds", type=int, default=0,
                    help="world-model rungs' seeds per committed view (minutes each)")
    ap.add_argument("--n-jobs", type=int, default=2)
    ap.add_argument("--runs-dir", default="runs")
    ap.add_argument("--timing", action="store_true", help="time the pixel-probe screen")
    ap.add_argument("--timing-views", type=int, default=40)
    ap.add_argument("--screen", type=int, default=0,
                    help="time a pixel-probe screen of N views with 2 processes")
    ap.add_argument("--report-only", action="store_true")
    args = ap.parse_args(argv)
    names = [rung(n.strip()).short for n in args.rungs.split(",") if n.strip()]
    wanted = set(args.views.split(",")) - {""}
    views = [v for v in SPAN if not wanted or v[0] in wanted]
    OUT.mkdir(parents=True, exist_ok=True)
    if args.timing and not args.report_only:
        (OUT / "timing.json").write_text(json.dumps(pixel_timing(args.timing_views), indent=1))
    if args.screen and not args.report_only:
        screen = pixel_timing(args.screen, processes=(2,))
        (OUT / f"screen-{args.screen}.json").write_text(json.dumps(screen, indent=1))
    if not args.report_only:
        for name in names:
            seeds = (args.committed_seeds if name == "pixel_probe"
                     else args.committed_world_seeds)
            run_rung(name, tasks_for(name, views, seed_list(0, args.seeds), seeds),
                     args.n_jobs, Path(args.runs_dir))
    print(f"CPU: {cpu_model()}")
    print(report([n for n in LADDER if n not in ("standard", "paper")]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
