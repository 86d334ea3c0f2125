"""Benchmark the viewpoint samplers on synthetic objectives with a known optimum.

For every objective, sampler and repetition this runs an in-memory Optuna study
(``vpopt.search.synthetic.simulate``; trial value = mean of 2 noisy runs with the
repetition's fixed seed list) and, after 10, 20 and 40 trials, takes the study's
recommendation (argmax of the sphere-GP posterior mean, as ``vpopt study`` does; best
evaluated point by posterior mean for the grid). Simple regret is reported two ways:

- ``angle``: great-circle distance in degrees from the recommendation to the optimum;
- ``gap``: expected-score gap ``f(optimum) - f(recommendation)`` (noise-free).

Each cell is the mean over repetitions with a 95% t-interval (``vpopt.stats``).

    python benchmarks/bench_search.py                # 20 reps, all samplers, ~minutes
    python benchmarks/bench_search.py --reps 3 --samplers sphere-gp random   # quick look
    python benchmarks/bench_search.py --first-rep 100   # held-out repetitions
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
import warnings
from typing import Any

import joblib
import pandas as pd

from vpopt.search.config import SamplerConfig
from vpopt.search.factory import make_sampler
from vpopt.search.space import SearchSpace, angular_distance
from vpopt.search.synthetic import LANDSCAPES, simulate
from vpopt.stats import mean_interval

SAMPLERS = ("sphere-gp", "tpe", "gp", "random", "grid")
CHECKPOINTS = (10, 20, 40)


def one_run(objective: str, sampler_name: str, rep: int, checkpoints: tuple[int, ...]
            ) -> list[dict[str, Any]]:
    """Regrets of one repetition at each checkpoint (rows of the results frame)."""
    import optuna

    warnings.simplefilter("ignore")
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    landscape, space = LANDSCAPES[objective], SearchSpace()
    sampler = make_sampler(SamplerConfig(name=sampler_name), space, seed=rep)
    t0 = time.perf_counter()
    recs = simulate(landscape, sampler, max(checkpoints), space=space,
                    seeds=(1000 + 2 * rep, 1001 + 2 * rep), checkpoints=checkpoints,
                    evaluated_only=sampler_name == "grid", recommend_seed=rep)
    wall = time.perf_counter() - t0
    opt = landscape.optimum
    best = float(landscape.expected(opt.theta, opt.phi))
    rows, last = [], None
    for n in checkpoints:
        last = recs.get(n, last)  # the grid stops at six trials: carry its answer forward
        angle = float(angular_distance([[last.theta, last.phi]], [[opt.theta, opt.phi]])[0])
        gap = best - float(landscape.expected(last.theta, last.phi))
        rows.append({"objective": objective, "sampler": sampler_name, "rep": rep,
                     "n_trials": n, "angle": angle, "gap": gap, "wall_s": wall})
    return rows


def cell(values: pd.Series) -> str:
    iv = mean_interval(values.to_numpy(), confidence=0.95)
    return f"{iv.estimate:.2f} [{iv.low:.2f}, {iv.high:.2f}]"


def table(frame: pd.DataFrame, objective: str, checkpoints: tuple[int, ...]) -> str:
    """Markdown table of one objective: angle and gap per sampler and checkpoint."""
    sub = frame[frame.objective == objective]
    head = ["sampler"] + [f"angle @{n}" for n in checkpoints] + [f"gap @{n}" for n in checkpoints]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name in dict.fromkeys(sub.sampler):
        s = sub[sub.sampler == name]
        angles = [cell(s[s.n_trials == n].angle) for n in checkpoints]
        gaps = [cell(s[s.n_trials == n].gap) for n in checkpoints]
        label = f"{name} (6 points)" if name == "grid" else name
        lines.append("| " + " | ".join([label, *angles, *gaps]) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=20)
    parser.add_argument("--first-rep", type=int, default=0,
                        help="repetition seeds are first-rep .. first-rep + reps - 1")
    parser.add_argument("--samplers", nargs="+", default=list(SAMPLERS))
    parser.add_argument("--objectives", nargs="+", default=list(LANDSCAPES))
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--csv", help="also write the per-repetition rows here")
    args = parser.parse_args(argv)
    reps = range(args.first_rep, args.first_rep + args.reps)
    jobs = [(o, s, r) for o in args.objectives for s in args.samplers for r in reps]
    t0 = time.perf_counter()
    with joblib.parallel_config(backend="loky", inner_max_num_threads=1):
        out = joblib.Parallel(n_jobs=args.n_jobs)(
            joblib.delayed(one_run)(o, s, r, CHECKPOINTS) for o, s, r in jobs)
    frame = pd.DataFrame([row for rows in out for row in rows])
    if args.csv:
        frame.to_csv(args.csv, index=False)
    print(f"# bench_search: {args.reps} reps from {args.first_rep}, {platform.machine()}, "
          f"{joblib.cpu_count()} cores, {time.perf_counter() - t0:.0f} s wall\n")
    for objective in args.objectives:
        opt = LANDSCAPES[objective].optimum
        print(f"## {objective} (optimum theta={opt.theta:g} phi={opt.phi:g}); "
              "angle in degrees, gap in score units\n")
        print(table(frame, objective, CHECKPOINTS) + "\n")
    per_run = frame.groupby("sampler").wall_s.mean()
    print("mean wall seconds per 40-trial run: "
          + ", ".join(f"{k} {v:.1f}" for k, v in per_run.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
