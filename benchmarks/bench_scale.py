"""How a study scales: measured here, simulated on many cores, and what concurrency costs.

Three parts, all printed (``--parts``; the committed output is
``benchmarks/scale-results/scale.md``):

- ``measured``: the same study at 1 and 2 processes, loky and Dask (a ``LocalCluster`` of
  1 or 2 one-thread workers) side by side: a synthetic objective burning ``--burn`` CPU
  seconds a run (``burning_wrapped_peak``, 1 seed a trial, so ``n_jobs = 2`` runs two
  trials at once) and, with ``--smoke-trials``, a study of the real objective at the
  ``smoke`` budget. The search stage's wall-clock (first trial's start to last trial's
  end, from the storage), the speedup over loky at 1 process, and each process's busy
  fraction (its runs' seconds over the stage's wall-clock).
- ``simulated``: the wall-clock of the committed studies (``reports/occluded-mf``,
  ``reports/occluded-standard``) at 2, 8, 32 and 128 cores, stage by stage, replayed from
  each run's committed ``compute_s`` with the code's dependency structure: the screen in
  batches of ``n_jobs`` runs (each batch waits for its slowest); the search with
  ``cores // seeds_per_trial`` trials at once, told in order
  (:mod:`vpopt.study.concurrent`); the race (:mod:`vpopt.decision.race`) stage by
  stage, one more seed per survivor a stage plus its one-seed look-ahead; the map checks
  in one batch. The critical path is the stage that stops shrinking.
- ``regret``: on ``bench_search.py``'s synthetic landscapes, the sphere sampler's regret
  after 20 trials when 1, 4 or 16 trials run at once (asked and told as the concurrent
  loop does: the others in flight are RUNNING trials to the sampler).

    python benchmarks/bench_scale.py                    # all three (about 15 minutes here)
    python benchmarks/bench_scale.py --parts simulated regret
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scale_parts import measured_rows, regret_rows, simulate_study  # noqa: E402

from vpopt.experiment.runner import cpu_model  # noqa: E402
from vpopt.stats import mean_interval  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
CORES = (2, 8, 32, 128)
STUDIES = ("occluded-mf", "occluded-standard")


def _machine() -> str:
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return f"{cpu_model()}, {os.cpu_count()} cores, load average {load}"


def measured(args: argparse.Namespace) -> str:
    lines = [f"## Measured here ({_machine()} at the start)\n"]
    with tempfile.TemporaryDirectory() as tmp:
        rows = measured_rows(Path(tmp), args.trials, args.burn, args.smoke_trials,
                             args.sleep)
    frame = pd.DataFrame(rows)
    lines.append(f"Search stage of a {args.trials}-trial study, 1 seed a trial, "
                 f"{args.burn:g} CPU s a run (synthetic; `sleeping`: {args.sleep:g} s of "
                 "sleep a run instead, the loop's own overhead, which other load barely "
                 f"touches), and of a {args.smoke_trials}-trial smoke study (the real "
                 "objective); speedup over loky at 1 process; busy: each process's run "
                 "seconds over the stage's wall-clock.\n")
    lines.append("| study | backend | processes | search wall s | speedup | busy per process |")
    lines.append("|---|---|---|---|---|---|")
    for study, part in frame.groupby("study", sort=False):
        base = float(part[(part.backend == "loky") & (part.processes == 1)].wall_s.iloc[0])
        for r in part.itertuples():
            busy = ", ".join(f"{b:.2f}" for b in r.busy)
            lines.append(f"| {study} | {r.backend} | {r.processes} | {r.wall_s:.1f} | "
                         f"{base / r.wall_s:.2f}x | {busy} |")
    lines.append(f"\nload average at the end: {_machine()}\n")
    return "\n".join(lines)


def simulated(args: argparse.Namespace) -> str:
    lines = ["## Simulated from the committed compute_s\n",
             "Wall-clock hours, stage by stage; runs replayed with their committed "
             "`compute_s` (one run a core; no run slower for sharing the machine).\n"]
    for name in STUDIES:
        sim = simulate_study(REPO / "reports" / name, CORES)
        lines.append(f"### {name} ({sim['runs']} runs, {sim['cpu_h']:.1f} CPU-hours)\n")
        lines.append("| cores | " + " | ".join(sim["stages"]) + " | total | speedup |")
        lines.append("|---|" + "---|" * (len(sim["stages"]) + 2))
        for cores in CORES:
            cells = [f"{sim['wall'][cores][s] / 3600:.2f}" for s in sim["stages"]]
            total = sum(sim["wall"][cores].values())
            first = sum(sim["wall"][CORES[0]].values())
            lines.append(f"| {cores} | " + " | ".join(cells) +
                         f" | {total / 3600:.2f} | {first / total:.1f}x |")
        lines.append(f"\ncritical path at {CORES[-1]} cores: {sim['critical']}\n")
    return "\n".join(lines)


def _cell(values) -> str:
    try:
        iv = mean_interval(values, method="t")
    except ValueError:  # one rep, or no spread
        return f"{values.mean():.2f}"
    return f"{iv.estimate:.2f} [{iv.low:.2f}, {iv.high:.2f}]"


def regret(args: argparse.Namespace) -> str:
    t0 = time.perf_counter()
    frame = pd.DataFrame(regret_rows(args.reps, (1, 4, 16), args.n_jobs))
    lines = [f"## What concurrency costs the search ({args.reps} reps a landscape, 20 "
             "trials, sphere-gp, held-out block)\n",
             "Mean regret after 20 trials [95% t-interval]: angle in degrees to the nearest "
             "optimum, gap in score units (noise-free), hit = share of reps with a trial "
             "within 10 degrees.\n",
             "| landscape | at once | angle | gap | hit |", "|---|---|---|---|---|"]
    for (land, width), part in frame.groupby(["objective", "width"], sort=False):
        cells = [_cell(part.angle.to_numpy()), _cell(part.gap.to_numpy()),
                 f"{part.hit.mean():.2f}"]
        lines.append(f"| {land} | {width} | " + " | ".join(cells) + " |")
    lines.append(f"\n({time.perf_counter() - t0:.0f} s on {_machine()})\n")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--parts", nargs="+", default=["measured", "simulated", "regret"],
                        choices=["measured", "simulated", "regret"])
    parser.add_argument("--trials", type=int, default=12, help="synthetic study trials")
    parser.add_argument("--burn", type=float, default=2.0,
                        help="CPU seconds a run of the synthetic study (0: skip it)")
    parser.add_argument("--sleep", type=float, default=1.0,
                        help="seconds a run of the sleeping study (0: skip it)")
    parser.add_argument("--smoke-trials", type=int, default=4,
                        help="trials of the smoke study (0: skip it)")
    parser.add_argument("--reps", type=int, default=8, help="regret: reps a landscape")
    parser.add_argument("--n-jobs", type=int, default=2, help="regret: processes")
    args = parser.parse_args(argv)
    print(f"# bench_scale: {' '.join(args.parts)}\n")
    for part in args.parts:
        print({"measured": measured, "simulated": simulated, "regret": regret}[part](args),
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
