"""What fewer CMA-ES generations buy: ``standard``'s noise, signal and price by generation.

A ``standard`` run is a world model (rollouts, VAE, MDN-RNN: about half its seconds)
then 60 CMA-ES generations from the reward model's start, evaluated every 5. Stopping
CMA-ES at generation ``G`` logs exactly the first ``G / 5`` of those evaluations
(``vpopt.objective.fidelity_stats.truncated_score``; tested at ``smoke``), so the
committed runs give every shorter budget's scores without computing anything. For each
``G`` this prints, over the committed runs (110 runs, 33 views):

- the within-view sd and the ICC [95% CI] (``vpopt.stats.variance_share``), the
  between-view sd;
- the seconds a run costs, ``t(G) = t_world + t_controller G / 60`` from the runs' own
  stage timings;
- the price ``s2 t`` (noise variance x seconds: what a mean of ``n`` runs divides by
  ``n``) and the same over ``standard``'s (the issue's target: at most 1/3);
- ``s2 / s2_between x t``: the seconds per unit of viewpoint signal, over
  ``standard``'s.

    python -P benchmarks/bench_generations.py     # seconds; writes fidelity-results/generations.*
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from vpopt.objective import fidelity_stats as fs
from vpopt.objective.budget import get_budget
from vpopt.stats.variance import variance_share

ROOT = Path(__file__).resolve().parents[1]
OUT = Path(__file__).resolve().parent / "fidelity-results"
CSVS = [ROOT / "reports" / "sphere-standard" / "runs.csv",
        ROOT / "reports" / "table3-standard" / "runs.csv"]
RUNS = ROOT / "reports" / "standard-runs"
WORLD_STAGES = ("data", "vae", "mdrnn")


def load_runs() -> list[dict]:
    """Each committed standard run once (by cache key): view, curve, start, stage seconds."""
    runs = pd.concat([pd.read_csv(p) for p in CSVS]).drop_duplicates("cache_key")
    out = []
    for key, theta, phi in zip(runs["cache_key"], runs["theta"], runs["phi"], strict=True):
        text = (RUNS / key / "result.json").read_text().split("\n", 1)[1]
        r = json.loads(text)
        out.append({"view": f"{theta:.3f}/{phi:.3f}", "curve": r["curve"],
                    "start": max(r["controller"]["init"]["totals"]), "score": r["score"],
                    "world_s": sum(r["timings"][k] for k in WORLD_STAGES),
                    "controller_s": r["timings"]["controller"],
                    "compute": f"{r['compute']['device']}/{r['compute']['precision']}"})
    return out


def _prices(groups: list[list[float]], seconds: float) -> tuple[float, float]:
    """``(s2 t, s2 / s2_between t)`` of one budget over these view groups."""
    vs = variance_share(groups)
    s2 = fs.noise_cost(dict(enumerate(groups)), seconds)["s2"]
    between = vs.between_sd ** 2
    return s2 * seconds, (s2 / between * seconds) if between > 0 else np.inf


def bootstrap_ratios(by_g: dict[int, list[list[float]]], seconds: dict[int, float],
                     full: int, n_boot: int, rng: np.random.Generator
                     ) -> dict[int, dict[str, tuple[float, float]]]:
    """95% percentile intervals of each budget's two price ratios to ``full``'s, the views
    resampled with replacement (the same views for every budget: the ratios are paired)."""
    n = len(by_g[full])
    draws: dict[int, list[tuple[float, float]]] = {g: [] for g in by_g}
    for _ in range(n_boot):
        pick = rng.integers(0, n, n)
        ref = _prices([by_g[full][i] for i in pick], seconds[full])
        for g, groups in by_g.items():
            got = _prices([groups[i] for i in pick], seconds[g])
            # no between-view signal in a resample (s2_between <= 0): an infinite price;
            # both infinite: no ratio (left out)
            draws[g].append((got[0] / ref[0], got[1] / ref[1] if np.isfinite(ref[1])
                             else np.nan))
    out = {}
    for g, d in draws.items():
        a = np.array(d, dtype=float)
        out[g] = {key: tuple(float(x) for x in np.percentile(col[~np.isnan(col)],
                                                            [2.5, 97.5], method="nearest"))
                  for key, col in (("s2_t_ratio_ci", a[:, 0]),
                                   ("per_signal_ratio_ci", a[:, 1]))}
    return out


def table(runs: list[dict], generations: tuple[int, ...], n_boot: int = 1000,
          seed: int = 0) -> list[dict]:
    full = get_budget("standard").generations
    t_world = float(np.mean([r["world_s"] for r in runs]))
    t_ctrl = float(np.mean([r["controller_s"] for r in runs]))
    rows = []
    for g in generations:
        groups: dict[str, list[float]] = {}
        for r in runs:
            groups.setdefault(r["view"], []).append(
                fs.truncated_score(r["curve"], g, r["start"]))
        if g == full:  # the truncation at the full budget is the recorded score itself
            assert all(np.isclose(fs.truncated_score(r["curve"], g), r["score"])
                       for r in runs)
        vs = variance_share(list(groups.values()))
        cost = fs.noise_cost(groups, t_world + t_ctrl * g / full)
        rows.append({"generations": g, "within_sd": vs.within_sd, "icc": vs.icc,
                     "icc_low": vs.low, "icc_high": vs.high, "between_sd": vs.between_sd,
                     **cost, "per_signal_t": cost["s2"] / max(vs.between_sd, 1e-12) ** 2
                     * cost["seconds"]})
    ref = next(r for r in rows if r["generations"] == full)
    for r in rows:
        r["s2_t_ratio"] = r["s2_t"] / ref["s2_t"]
        r["per_signal_ratio"] = r["per_signal_t"] / ref["per_signal_t"]
    views = sorted({r["view"] for r in runs})
    by_g = {g: [[fs.truncated_score(r["curve"], g, r["start"]) for r in runs
                 if r["view"] == v] for v in views] for g in generations}
    cis = bootstrap_ratios(by_g, {r["generations"]: r["seconds"] for r in rows}, full,
                           n_boot, np.random.default_rng(seed))
    for r in rows:
        r.update(cis[r["generations"]])
    return rows


def _ci(row: dict, key: str) -> str:
    low, high = row[f"{key}_ci"]
    return f"{row[key]:.2f} [{low:.2f}, {'∞' if np.isinf(high) else f'{high:.2f}'}]"


def markdown(rows: list[dict], runs: list[dict]) -> str:
    kinds = pd.Series([r["compute"] for r in runs]).value_counts().to_dict()
    head = ("| CMA-ES generations | within-view sd | ICC [95% CI] | between-view sd | "
            "s/run | s² t / standard's [95% CI] | s²/s²_between · t / standard's "
            "[95% CI] |\n"
            "|---|---|---|---|---|---|---|\n")
    body = "".join(
        f"| {r['generations']}{' (the start)' if r['generations'] == 0 else ''} | "
        f"{r['within_sd']:.2f} | {r['icc']:.2f} [{r['icc_low']:.2f}, {r['icc_high']:.2f}] | "
        f"{r['between_sd']:.2f} | {r['seconds']:.0f} | {_ci(r, 's2_t_ratio')} | "
        f"{_ci(r, 'per_signal_ratio')} |\n" for r in rows)
    return (f"{len(runs)} committed standard runs over "
            f"{len({r['view'] for r in runs})} views (computed as {kinds}; seconds are "
            "their recorded stage seconds, two runs sharing 2 cores; intervals: the views "
            "resampled, 1,000 times, paired across budgets)\n\n" + head + body)


def main() -> int:
    runs = load_runs()
    rows = table(runs, (0, 5, 10, 15, 20, 30, 40, 50, 60))
    text = markdown(rows, runs)
    OUT.mkdir(exist_ok=True)
    clean = [{k: (None if isinstance(v, float) and not np.isfinite(v) else v)
              for k, v in r.items()} for r in rows]  # JSON has no infinity: null
    for r in clean:
        for key in ("s2_t_ratio_ci", "per_signal_ratio_ci"):
            r[key] = [x if np.isfinite(x) else None for x in r[key]]
    (OUT / "generations.json").write_text(json.dumps(clean, indent=1, allow_nan=False)
                                          + "\n")
    (OUT / "generations.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
