"""Is the map of the worse region honest? Simulated studies where the truth is known.

For every landscape, noise cell and repetition this runs an in-memory study of 30 trials
with the default sampler (``SphereGPSampler``, ``vpopt.search.simulate.simulate``; trial
value = mean of 2 noisy runs), takes the study's recommendation (posterior-mean argmax)
and maps the worse region at it (``vpopt.decision.worse_region``, P >= 0.95) twice: with
the noise the GP learns (``learned``) and with the noise measured from the two seeds'
spread as a floor (``measured``). Against the truth (the expected score of every cell
and of the recommendation, noise-free) it reports, area-weighted over the zone:

- ``flagged``: the flagged share of the zone (mean over repetitions);
- ``false``: of the flagged area, the share NOT truly worse than ``f(rec) - delta``,
  pooled over repetitions (target <= 5%), and in brackets the share of repetitions whose
  own false share exceeds 5% (of those that flag anything);
- ``power``: of the truly-worse-by-delta area, the share flagged (pooled).

``delta`` is ``0.1 x`` the landscape's range of expected scores over the zone (``0.1 x
HEIGHT`` on ``flat``) and ``0.25 x HEIGHT``. Noise cells: ``synthetic`` (the landscapes'
own noise, about 0.25 per trial value) and ``large`` (an extra per-run term, sd
``EXTRA_SD``, so that a trial value's noise sd is about ``0.5 x HEIGHT``, closer to the
real study's noise-to-signal ratio).

    python -P benchmarks/bench_worse_region.py                 # 20 reps, 2 processes
    python -P benchmarks/bench_worse_region.py --reps 3 --landscapes wrapped_peak
    python -P benchmarks/bench_worse_region.py --study reports/sphere-standard  # noise check
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import joblib
import numpy as np
import pandas as pd

from vpopt.decision.worse_region import replicate_noise, worse_region
from vpopt.objective.result import top_quartile_mean
from vpopt.objective.synthetic import (
    BASE,
    CURVE_SD,
    HEIGHT,
    LANDSCAPES,
    RUN_SD,
    SHARED_SD,
    START,
    Landscape,
)
from vpopt.search.gp import SphereGP
from vpopt.search.sampler import SphereGPSampler
from vpopt.search.simulate import simulate
from vpopt.search.space import SearchSpace

N_TRIALS, EXTRA_SD = 30, 1.35
NOISE = {"synthetic": 0.0, "large": EXTRA_SD}
ALL = {**LANDSCAPES, "flat": Landscape("flat", ())}


@dataclasses.dataclass(frozen=True)
class NoisierLandscape(Landscape):
    """A landscape whose run scores carry an extra seeded normal term (sd ``extra_sd``)."""

    extra_sd: float = 0.0

    def noisy_score(self, theta: float, phi: float, seed: int, n_logged: int = 40,
                    every: int = 1) -> tuple[float, list[tuple[int, float]]]:
        score, curve = super().noisy_score(theta, phi, seed, n_logged, every)
        rng = np.random.default_rng([int(round(theta * 1e6)) % 2**32,
                                     int(round(phi * 1e6)), int(seed), 77])
        return score + float(rng.normal(0.0, self.extra_sd)), curve


def score_of_asymptote(n_draws: int = 1000, n_logged: int = 40) -> Any:
    """``A -> E[score]``: a run's expected score given its noise-free asymptote ``A``.

    The score is the top-quartile mean of a noisy rising curve, so it is close to but not
    exactly ``A``; the truth is measured in score units (common random numbers, a fine
    grid of ``A``, linear interpolation).
    """
    rng = np.random.default_rng(12345)
    grid = np.linspace(BASE - 1.0, BASE + 2.5 * HEIGHT, 71)
    eps = rng.normal(0.0, np.hypot(SHARED_SD, RUN_SD), n_draws)
    curve = rng.normal(0.0, CURVE_SD, (n_draws, n_logged))
    progress = 1.0 - np.exp(-4.0 * np.arange(1, n_logged + 1) / n_logged)
    means = [np.mean([top_quartile_mean(START + (a + e - START) * progress + c)
                      for e, c in zip(eps, curve, strict=True)]) for a in grid]
    return lambda a: np.interp(a, grid, means)


def one_run(name: str, noise: str, rep: int, g: Any) -> list[dict[str, Any]]:
    """The rows of one repetition: one per (delta, noise model)."""
    import optuna

    warnings.simplefilter("ignore")
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    base = ALL[name]
    land = NoisierLandscape(base.name, base.bumps, NOISE[noise]) if NOISE[noise] else base
    space, seeds = SearchSpace(), (1000 + 2 * rep, 1001 + 2 * rep)
    zone, trials = space.zone(), []
    t0 = time.perf_counter()
    rec = simulate(land, SphereGPSampler(seed=rep), N_TRIALS, space=space, seeds=seeds,
                   recommend_seed=rep, trials_out=trials)[N_TRIALS]
    pts = np.array([[t.params["theta"], t.params["phi"], zone.radius[0]] for t in trials])
    vals = np.array([t.value for t in trials])
    scores = [[land.noisy_score(p[0], p[1], s)[0] for s in seeds] for p in pts]
    noise_est = replicate_noise(scores)
    true_rec, rows, true = float(g(base.expected(rec.theta, rec.phi))), [], None
    for dname in ("0.1 range", "0.25 HEIGHT"):
        for model, nv in (("learned", None), ("measured", np.array(noise_est.variance))):
            if true is None:  # the truth on the map's cells, from the first map's grid
                r = worse_region(zone, pts, vals, rec.point(), 1.0, seed=rep)
                true = g(base.expected(*_centres(r)))
                span = float(true.max() - true.min()) or float(g(BASE + HEIGHT) - g(BASE))
            delta = 0.1 * span if dname == "0.1 range" else 0.25 * HEIGHT
            worse = true < true_rec - delta
            r = worse_region(zone, pts, vals, rec.point(), delta, noise_variance=nv, seed=rep)
            a = r.area
            rows.append({"landscape": name, "noise": noise, "rep": rep, "delta_kind": dname,
                         "delta": delta, "model": model, "zone": a.sum(),
                         "flagged": a[r.flagged].sum(), "worse": a[worse].sum(),
                         "false": a[r.flagged & ~worse].sum(),
                         "hit": a[r.flagged & worse].sum(),
                         "trial_sd": noise_est.trial_sd, "learned_sd": r.noise["learned_sd"],
                         "wall_s": time.perf_counter() - t0})
    return rows


def _centres(region: Any) -> tuple[np.ndarray, np.ndarray]:
    pan, tilt = region.pan_edges, region.tilt_edges
    return np.meshgrid((pan[:-1] + pan[1:]) / 2, (tilt[:-1] + tilt[1:]) / 2)


def summarise(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per landscape, noise cell, delta and noise model (module docstring)."""
    out = []
    keys = ["landscape", "noise", "delta_kind", "model"]
    for key, s in frame.groupby(keys, sort=False):
        own = (s["false"] / s["flagged"])[s["flagged"] > 0]
        out.append(dict(zip(keys, key, strict=True)) | {
            "delta": s["delta"].mean(), "trial_sd": s["trial_sd"].mean(),
            "learned_sd": s["learned_sd"].mean(),
            "flagged": (s["flagged"] / s["zone"]).mean(),
            "false": s["false"].sum() / s["flagged"].sum() if s["flagged"].sum() else 0.0,
            "reps_over_5": f"{int((own > 0.05).sum())}/{len(own)}",
            "power": s["hit"].sum() / s["worse"].sum() if s["worse"].sum() else float("nan"),
            "worse": (s["worse"] / s["zone"]).mean()})
    return pd.DataFrame(out)


def markdown(summary: pd.DataFrame) -> str:
    head = ["landscape", "noise (trial sd; GP learned sd)", "delta", "truly worse"]
    for m in ("learned", "measured"):
        head += [f"{m}: flagged", f"{m}: false [reps > 5%]", f"{m}: power"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (land, noise, dk), s in summary.groupby(["landscape", "noise", "delta_kind"],
                                                 sort=False):
        by = {r["model"]: r for r in s.to_dict(orient="records")}
        first = by["learned"]
        row = [land, f"{noise} ({first['trial_sd']:.2f}; {first['learned_sd']:.2f})",
               f"{dk} = {first['delta']:.2f}", f"{first['worse']:.1%}"]
        for m in ("learned", "measured"):
            r = by[m]
            row += [f"{r['flagged']:.2%}", f"{r['false']:.1%} [{r['reps_over_5']}]",
                    "-" if np.isnan(r["power"]) else f"{r['power']:.2f}"]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def study_check(folder: str, deltas: tuple[float, ...] = (0.5, 1.0, 2.0)) -> str:
    """The noise model on a study's report folder: the GP's learned noise against the
    seeds' spread, and the map at the recommendation both ways."""
    runs = pd.read_csv(Path(folder) / "runs.csv")
    best = json.loads((Path(folder) / "best.json").read_text())
    search = runs[runs["stage"] == "search"].sort_values(["trial", "seed_index"])
    by = search.groupby("trial")
    pts = np.column_stack([by["theta"].first(), by["phi"].first(), by["radius"].first()])
    vals, scores = by["score"].mean().to_numpy(), [list(s) for _, s in by["score"]]
    numbers = [int(k) for k in by.groups]
    zone = SearchSpace(**best["provenance"]["config"]["search"]).zone()
    vp = best["recommendation"]["viewpoint"]
    rec = [vp["theta"], vp["phi"], vp["radius"]]
    two_way, pooled = replicate_noise(scores), replicate_noise(scores, shared_seeds=False)
    learned = SphereGP(zone, random_state=0).fit(pts, vals)  # the plane plot's fit
    out = [f"## {folder}: {len(vals)} trials x {len(scores[0])} seeds, trial values sd "
           f"{vals.std():.2f}, recommendation theta={rec[0]:g} phi={rec[1]:g}\n",
           f"- learned (search's fit): noise sd {learned.noise_sd:.2f}, length scale "
           f"{np.degrees(2 * np.arcsin(learned.lengthscale / 2)):.1f} deg, latent posterior "
           f"sd at the trials median {np.median(learned.predict(pts)[1]):.2f}",
           f"- measured, two-way (seed effect removed): run sd {two_way.run_sd:.2f} (df "
           f"{two_way.df}), trial-mean sd {two_way.trial_sd:.2f}",
           f"- measured, pooled within-trial: run sd {pooled.run_sd:.2f} (df {pooled.df}), "
           f"trial-mean sd {pooled.trial_sd:.2f}\n",
           "| delta | learned: share, trials inside | measured: share, trials inside |",
           "|---|---|---|"]
    for delta in deltas:
        cells = []
        for nv in (None, np.array(two_way.variance)):
            r = worse_region(zone, pts, vals, rec, delta, noise_variance=nv,
                             trial_numbers=numbers)
            cells.append(f"{r.share:.1%}, {len(r.trials_inside)}")
        out.append(f"| {delta:g} | {cells[0]} | {cells[1]} |")
    return "\n".join(out)


def cpu_name() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return "unknown CPU"
    names = [ln.split(":", 1)[1].strip() for ln in out.splitlines()
             if ln.startswith("Model name")]
    return names[0] if names else "unknown CPU"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=20)
    parser.add_argument("--landscapes", nargs="+", default=list(ALL), choices=list(ALL))
    parser.add_argument("--noise", nargs="+", default=list(NOISE), choices=list(NOISE))
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--csv", help="also write the per-repetition rows here")
    parser.add_argument("--from-csv", help="summarise the rows of an earlier --csv")
    parser.add_argument("--study", help="only check the noise model on this report folder "
                                        "(reports/sphere-standard)")
    args = parser.parse_args(argv)
    if args.study:
        print(study_check(args.study))
        return 0
    t0 = time.perf_counter()
    if args.from_csv:
        frame = pd.read_csv(args.from_csv)
        args.reps = int(frame["rep"].max()) + 1
    else:
        g = score_of_asymptote()
        jobs = [(n, c, r) for n in args.landscapes for c in args.noise
                for r in range(args.reps)]
        with joblib.parallel_config(backend="loky", inner_max_num_threads=1):
            out = joblib.Parallel(n_jobs=args.n_jobs)(
                joblib.delayed(one_run)(n, c, r, g) for n, c, r in jobs)
        frame = pd.DataFrame([row for rows in out for row in rows])
    if args.csv:
        frame.to_csv(args.csv, index=False)
    where = (f"rows of {args.from_csv}" if args.from_csv else
             f"{cpu_name()}, {joblib.cpu_count()} cores, {time.perf_counter() - t0:.0f} s wall")
    print(f"# bench_worse_region: {N_TRIALS} trials x 2 seeds, sphere-gp, reps 0.."
          f"{args.reps - 1}, level 0.95; {where}\n")
    print(markdown(summarise(frame)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
