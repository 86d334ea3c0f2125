"""Benchmark the viewpoint samplers on synthetic objectives with a known optimum.

For every objective, sampler and repetition this runs an in-memory Optuna study
(``vpopt.search.simulate.simulate``; trial value = mean of 2 noisy runs with the
repetition's fixed seed list) and, after 10, 20 and 40 trials, takes the study's
recommendation (argmax of the sphere-GP posterior mean, as ``vpopt study`` does; best
evaluated point by posterior mean for the grid). Simple regret is reported two ways:

- ``angle``: great-circle distance in degrees from the recommendation to the nearest
  optimum (``twin_peaks`` has two);
- ``gap``: expected-score gap ``f(optimum) - f(recommendation)`` (noise-free);
- ``hit``: share of repetitions in which some trial came within 10 degrees of an optimum.

Each cell is the mean over repetitions with a 95% t-interval (``vpopt.stats``).
Two blocks of repetitions: ``tuning`` (0 .. reps-1, the defaults were chosen on these)
and ``held-out`` (1000 .. 1000+reps-1, never looked at while choosing). ``--block``
picks one or both.

    python benchmarks/bench_search.py                      # both blocks, 30 reps each
    python benchmarks/bench_search.py --block held-out --samplers sphere-gp random tpe
    python benchmarks/bench_search.py --warm-start --samplers sphere-gp   # paper points first
    python -P benchmarks/bench_search.py --screen 0.7 --block held-out --objectives narrow_peak

``--screen RHO`` (multi-fidelity): beside the plain sphere-gp search on the same
repetitions, the same search with a cheap screen rung mapped first (``--screen-points``
Sobol points, one run each) and used as the GP's prior mean (``vpopt.search.prior``),
as a ``[fidelities]`` study does. The screen is ``vpopt.objective.synthetic.ScreenField``:
``c1 (expected - BASE) + k g + noise`` with a smooth bias ``g`` drawn per repetition and
``corr(screen, expected) = RHO`` over the zone; the measured correlation at the screen
points is printed. Regret counts decision-rung trials only (the screen is extra).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
import warnings
from typing import Any

import joblib
import pandas as pd

from vpopt.experiment.runner import cpu_model
from vpopt.objective.synthetic import LANDSCAPES, ScreenField
from vpopt.search.config import SamplerConfig
from vpopt.search.factory import make_sampler
from vpopt.search.simulate import simulate
from vpopt.search.space import SearchSpace, angular_distance
from vpopt.stats import mean_interval

SAMPLERS = ("sphere-gp", "sphere-botorch", "tpe", "random", "grid")
CHECKPOINTS = (10, 20, 40)
BLOCKS = {"tuning": 0, "held-out": 1000}


def _nearest(theta: float, phi: float, optima: list[Any]) -> float:
    return min(float(angular_distance([[theta, phi]], [[o.theta, o.phi]])[0]) for o in optima)


def one_run(objective: str, sampler_name: str, rep: int, checkpoints: tuple[int, ...],
            warm_start: bool = False) -> list[dict[str, Any]]:
    """Regrets of one repetition at each checkpoint (rows of the results frame)."""
    import optuna

    warnings.simplefilter("ignore")
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    landscape, space = LANDSCAPES[objective], SearchSpace()
    sampler = make_sampler(SamplerConfig(name=sampler_name), space, seed=rep)
    t0 = time.perf_counter()
    trials: list[Any] = []
    recs = simulate(landscape, sampler, max(checkpoints), space=space,
                    seeds=(1000 + 2 * rep, 1001 + 2 * rep), checkpoints=checkpoints,
                    evaluated_only=sampler_name == "grid", recommend_seed=rep,
                    warm_start=warm_start and sampler_name != "grid", trials_out=trials)
    wall = time.perf_counter() - t0
    return _rows(objective, sampler_name, rep, checkpoints, recs, trials, wall)


def _rows(objective: str, label: str, rep: int, checkpoints: tuple[int, ...],
          recs: dict[int, Any], trials: list[Any], wall: float) -> list[dict[str, Any]]:
    landscape = LANDSCAPES[objective]
    optima = landscape.optima
    best = max(float(landscape.expected(o.theta, o.phi)) for o in optima)
    rows, last = [], None
    for n in checkpoints:
        last = recs.get(n, last)  # the grid stops at six trials: carry its answer forward
        seen = [_nearest(t.params["theta"], t.params["phi"], optima) for t in trials[:n]]
        rows.append({"objective": objective, "sampler": label, "rep": rep,
                     "n_trials": n, "angle": _nearest(last.theta, last.phi, optima),
                     "gap": best - float(landscape.expected(last.theta, last.phi)),
                     "hit": float(min(seen) < 10.0), "wall_s": wall})
    return rows


def screen_table(objective: str, rep: int, correlation: float, n_points: int
                 ) -> tuple[Any, Any]:
    """The repetition's screen: ``(points, scores)`` at ``n_points`` Sobol points (seeded by
    the repetition, as a study seeds them by its root seed), one screen run each."""
    import numpy as np

    field = ScreenField(LANDSCAPES[objective], correlation=correlation, bias_seed=rep)
    points = SearchSpace().zone().qmc(n_points, 5000 + rep)
    return points, np.array([field.score(t, p, 500000 + rep) for t, p, _ in points])


def one_screened_run(objective: str, rep: int, checkpoints: tuple[int, ...],
                     correlation: float, n_points: int) -> list[dict[str, Any]]:
    """:func:`one_run` of sphere-gp with the screen as the GP's prior mean (``--screen``)."""
    import numpy as np
    import optuna

    from vpopt.search.gp import recommend
    from vpopt.search.prior import ScreenPrior
    from vpopt.study.trials import suggest_viewpoint

    warnings.simplefilter("ignore")
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    landscape, space, cfg = LANDSCAPES[objective], SearchSpace(), SamplerConfig()
    zone, t0 = space.zone(), time.perf_counter()
    points, scores = screen_table(objective, rep, correlation, n_points)
    prior = ScreenPrior.from_table(zone, points, scores, random_state=rep,
                                   lengthscale_deg=cfg.explore_lengthscale)
    sampler = make_sampler(cfg, space, seed=rep)
    sampler.set_prior(prior)
    study = optuna.create_study(direction="maximize", sampler=sampler)
    seeds, recs = (1000 + 2 * rep, 1001 + 2 * rep), {}

    def value(trial: Any) -> float:
        vp = suggest_viewpoint(trial, argparse.Namespace(search=space))
        return float(np.mean([landscape.noisy_score(vp.theta, vp.phi, s)[0] for s in seeds]))

    for n in sorted(checkpoints):
        study.optimize(value, n_trials=n - len(study.trials))
        x = np.array([[t.params["theta"], t.params["phi"], zone.radius[0]]
                      for t in study.trials])
        recs[n] = recommend(zone, x, np.array([t.value for t in study.trials]), rep,
                            prior=prior)[0]
    rows = _rows(objective, f"sphere-gp + screen (rho {correlation:g})", rep, checkpoints,
                 recs, study.trials, time.perf_counter() - t0)
    measured = float(np.corrcoef(scores, landscape.expected(points[:, 0], points[:, 1]))[0, 1])
    return [{**row, "screen_corr": measured} for row in rows]


def cell(values: pd.Series) -> str:
    iv = mean_interval(values.to_numpy(), confidence=0.95)
    return f"{iv.estimate:.2f} [{iv.low:.2f}, {iv.high:.2f}]"


def table(frame: pd.DataFrame, objective: str, checkpoints: tuple[int, ...]) -> str:
    """Markdown table of one objective: angle and gap per sampler and checkpoint."""
    sub = frame[frame.objective == objective]
    head = (["sampler"] + [f"angle @{n}" for n in checkpoints]
            + [f"gap @{n}" for n in checkpoints] + [f"hit @{n}" for n in checkpoints])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name in dict.fromkeys(sub.sampler):
        s = sub[sub.sampler == name]
        angles = [cell(s[s.n_trials == n].angle) for n in checkpoints]
        gaps = [cell(s[s.n_trials == n].gap) for n in checkpoints]
        hits = [f"{s[s.n_trials == n].hit.mean():.2f}" for n in checkpoints]
        label = f"{name} (6 points)" if name == "grid" else name
        lines.append("| " + " | ".join([label, *angles, *gaps, *hits]) + " |")
    return "\n".join(lines)


def run_block(args: argparse.Namespace, first: int) -> pd.DataFrame:
    reps = range(first, first + args.reps)
    jobs = [joblib.delayed(one_run)(o, s, r, CHECKPOINTS, args.warm_start)
            for o in args.objectives for s in args.samplers for r in reps]
    if args.screen is not None:  # beside the plain samplers, on the same repetitions
        jobs += [joblib.delayed(one_screened_run)(o, r, CHECKPOINTS, args.screen,
                                                  args.screen_points)
                 for o in args.objectives for r in reps]
    with joblib.parallel_config(backend="loky", inner_max_num_threads=1):
        out = joblib.Parallel(n_jobs=args.n_jobs)(jobs)
    return pd.DataFrame([row for rows in out for row in rows])


def screen_line(frame: pd.DataFrame, objective: str) -> str:
    """The measured screen correlation of ``objective``'s repetitions, if screened."""
    if "screen_corr" not in frame:
        return ""
    corr = frame[(frame.objective == objective) & frame.screen_corr.notna()]
    corr = corr.drop_duplicates("rep").screen_corr
    return (f"screen: corr(screen, expected) at its points, mean {corr.mean():.3f} "
            f"[min {corr.min():.3f}, max {corr.max():.3f}] over {len(corr)} reps\n\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=30)
    parser.add_argument("--block", choices=[*BLOCKS, "both"], default="both")
    parser.add_argument("--samplers", nargs="+", default=list(SAMPLERS))
    parser.add_argument("--objectives", nargs="+", default=list(LANDSCAPES))
    parser.add_argument("--warm-start", action="store_true",
                        help="enqueue the paper's six viewpoints first (as studies do)")
    parser.add_argument("--screen", type=float, metavar="RHO",
                        help="also run sphere-gp with a screen of correlation RHO as the "
                             "GP's prior mean (multi-fidelity; docs/search.md)")
    parser.add_argument("--screen-points", type=int, default=512)
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--csv", help="also write the per-repetition rows here")
    args = parser.parse_args(argv)
    blocks = list(BLOCKS) if args.block == "both" else [args.block]
    frames = []
    for block in blocks:
        t0 = time.perf_counter()
        frame = run_block(args, BLOCKS[block])
        frame.insert(0, "block", block)
        frames.append(frame)
        first = BLOCKS[block]
        print(f"# bench_search, {block} block: reps {first}..{first + args.reps - 1}, "
              f"warm start {'on' if args.warm_start else 'off'}, {platform.machine()}, "
              f"{joblib.cpu_count()} cores, {time.perf_counter() - t0:.0f} s wall, CPU "
              f"{cpu_model()}, load average {os.getloadavg()[0]:.1f} at the end\n")
        for objective in args.objectives:
            opts = " and ".join(f"theta={o.theta:g} phi={o.phi:g}"
                                for o in LANDSCAPES[objective].optima)
            print(f"## {objective} (optimum {opts}); angle in degrees, gap in score "
                  "units, hit = share of reps with a trial within 10 degrees\n")
            print(screen_line(frame, objective) + table(frame, objective, CHECKPOINTS) + "\n")
        per_run = frame.groupby("sampler").wall_s.mean()
        print("mean wall seconds per 40-trial run: "
              + ", ".join(f"{k} {v:.1f}" for k, v in per_run.items()) + "\n", flush=True)
    if args.csv:
        pd.concat(frames).to_csv(args.csv, index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
