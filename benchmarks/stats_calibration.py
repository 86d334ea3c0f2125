"""Calibration of vpopt.stats: measured coverage and type-I error, printed as markdown.

    python -P benchmarks/stats_calibration.py [--sims 2000] [--resamples 999] [--seed 20240]

Prints, for the tables in docs/statistics.md:

1. coverage of each mean interval (bootstrap-t, t, BCa, percentile) x distribution x n,
   with the targets of issue 11 checked;
2. coverage of each difference interval (bootstrap-t, Welch, BCa, percentile), b at
   three times a's scale;
3. the smallest n from which each method's Gaussian coverage is within the tolerance,
   next to ``vpopt.stats.VERIFIED_MIN_N`` (which drives the ``warning`` fields);
4. type-I error of each test under the null x scenario (Gaussian/lognormal, spread
   ratio 1 and 3, the wider sample also the more skewed; paired tests on differences)
   x n, with the targets checked;
5. the power ``compare`` reports against the power measured by simulation;
6. family-wise error over 6 equal viewpoints (pairwise Welch with/without Holm, Dunnett);
7. seeds per viewpoint needed to detect the paper's Table III differences.

Everything is seeded, so a rerun prints the same numbers on the same library versions.
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import platform
import sys
import time

import numpy as np
import scipy
import statsmodels

from vpopt.experiment.runner import cpu_model
from vpopt.stats import (
    COVERAGE_TOLERANCE,
    VERIFIED_MIN_N,
    min_detectable_difference,
    seeds_needed,
    viewpoint_key,
)
from vpopt.stats import calibration as cal

SIZES = (4, 8, 16)
NULL_SIZES = (4, 8, 16)
FLOOR_SIZES = (8, 16)
POWER_CELLS = ((1.0, 4), (2.0, 4), (1.0, 8), (2.0, 8))
FWER_SIZES = (2, 4, 8)
NOMINAL = 0.95
ALPHA = 0.05

#: The paper's Table III scores (top-25% mean reward), (theta, phi) -> score.
TABLE_III = {(0, 30): -3.52, (45, 30): -3.77, (90, 30): -3.06,
             (0, 45): -3.89, (45, 45): -4.11, (90, 45): -3.83}
SDS = (0.1, 0.2, 0.3, 0.5)


def markdown(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def pct(x: float) -> str:
    return f"{100 * x:.1f}"


def coverage_tables(args, gen) -> dict[tuple[str, str, str], dict[int, float]]:
    measured: dict[tuple[str, str, str], dict[int, float]] = {}
    for kind, methods, fn in (("mean", cal.MEAN_INTERVALS, cal.mean_coverage),
                              ("difference", cal.DIFFERENCE_INTERVALS, cal.difference_coverage)):
        rows = []
        for method, dist in itertools.product(methods, cal.DISTRIBUTIONS):
            cells = {n: fn(method, dist, n, n_sims=args.sims, n_resamples=args.resamples,
                           rng=gen) for n in SIZES}
            measured[(kind, method, dist)] = cells
            rows.append([method, dist] + [pct(cells[n]) for n in SIZES]
                        + ([mean_target(dist, cells)] if kind == "mean" else []))
        print(f"\n### Coverage (%) of nominal 95% intervals for the {kind}\n")
        extra = ["targets met"] if kind == "mean" else []
        print(markdown(["method", "distribution"] + [f"n={n}" for n in SIZES] + extra, rows))
    return measured


def mean_target(dist: str, cells: dict[int, float]) -> str:
    """Issue 11: Gaussian >= 93.5% at n = 4 and 95 +- 1.5 from n = 8; lognormal >= 90 / 92."""
    if dist == "gaussian":
        ok = cells[4] >= 0.935 and all(abs(cells[n] - NOMINAL) <= 0.015 for n in (8, 16))
    else:
        ok = cells[4] >= 0.90 and all(cells[n] >= 0.92 for n in (8, 16))
    return "yes" if ok else "no"


def verified_table(measured) -> None:
    rows = []
    for (kind, method, dist), cells in measured.items():
        if dist != "gaussian":
            continue
        # the bootstrap-t difference interval is the test's hull: conservative by design,
        # so only under-coverage counts against it
        one_sided = kind == "difference" and method == "bootstrap-t"
        ok = [cells[n] >= NOMINAL - COVERAGE_TOLERANCE
              and (one_sided or cells[n] <= NOMINAL + COVERAGE_TOLERANCE) for n in SIZES]
        # smallest n from which every larger measured n is within tolerance
        first = next((n for i, n in enumerate(SIZES) if all(ok[i:])), None)
        const = VERIFIED_MIN_N[kind].get(method)
        if first == const or (first == SIZES[0] and const < SIZES[0]) or (
                first is None and const > SIZES[-1]):
            agree = "yes" if first == const else "consistent (outside the measured n)"
        else:
            agree = "NO: update VERIFIED_MIN_N"
        rows.append([kind, method, str(first or f">{SIZES[-1]}"), str(const), agree])
    print(f"\n### Smallest verified n (Gaussian, within {100 * COVERAGE_TOLERANCE:g} points)\n")
    print(markdown(["interval", "method", "measured", "VERIFIED_MIN_N", "agrees"], rows))


def null_tables(args, gen) -> None:
    rows = []
    for test, scenario in itertools.product(cal.NULL_TESTS, cal.NULL_SCENARIOS):
        cells = [cal.type_one_error(test, n, scenario, n_sims=args.sims, alpha=ALPHA,
                                    n_resamples=args.resamples, rng=gen) for n in NULL_SIZES]
        ok = all(c <= (0.08 if n == 4 else 0.06) for n, c in zip(NULL_SIZES, cells,
                                                                 strict=True))
        rows.append([test, scenario] + [pct(c) for c in cells] + ["yes" if ok else "no"])
    print(f"\n### Type-I error (%) at alpha = {ALPHA:g}, n runs per viewpoint\n")
    print("(paired tests: the same scenarios as differences a - b of runs sharing a seed; "
          "target: <= 8% at n = 4, <= 6% from n = 8)\n")
    print(markdown(["test", "null scenario"] + [f"n={n}" for n in NULL_SIZES]
                   + ["target met"], rows))
    rows = []
    for test in ("bootstrap-t", "welch", "paired", "paired-t"):
        for effect, n in POWER_CELLS:
            got, said = cal.measured_power(test, n, effect, n_sims=args.power_sims,
                                           alpha=ALPHA, n_resamples=args.resamples, rng=gen)
            rows.append([test, f"{effect:g}", str(n), f"{said:.3f}", f"{got:.3f}",
                         f"{said - got:+.3f}"])
    print(f"\n### Power reported by compare vs measured ({args.power_sims} Gaussian data "
          "sets per cell; d in sd units, paired: sd of the differences)\n")
    print(markdown(["test", "d", "n", "reported", "measured", "difference"], rows))
    rows = []
    for proc in ("none", "holm", "dunnett"):
        sims = args.dunnett_sims if proc == "dunnett" else args.sims
        cells = [cal.familywise_error(proc, n, k=6, n_sims=sims, alpha=ALPHA, rng=gen)
                 for n in FWER_SIZES]
        label = {"none": "all pairs, Welch, unadjusted", "holm": "all pairs, Welch + Holm",
                 "dunnett": "5 vs baseline, Dunnett"}[proc]
        rows.append([label, str(sims)] + [pct(c) for c in cells])
    print("\n### Family-wise error (%) over 6 equal Gaussian viewpoints, alpha = 0.05\n")
    print(markdown(["procedure", "sims"] + [f"n={n}" for n in FWER_SIZES], rows))


def floor_table(args, gen) -> None:
    """The two-sample skewed cells beside their one-sample floor, on 4x the data sets."""
    sims = 4 * args.sims
    two = [cal.type_one_error("bootstrap-t", n, "lognormal-3x", n_sims=sims, alpha=ALPHA,
                              n_resamples=args.resamples, rng=gen) for n in FLOOR_SIZES]
    one = [cal.wider_sample_alone_error(n, n_sims=sims, alpha=ALPHA,
                                        n_resamples=args.resamples, rng=gen)
           for n in FLOOR_SIZES]
    se = 100 * math.sqrt(ALPHA * (1 - ALPHA) / sims)
    print(f"\n### The floor under lognormal-3x: the wider sample alone ({sims} data sets "
          f"per cell, Monte Carlo SE {se:.1f} points)\n")
    print(markdown(["test", "data"] + [f"n={n}" for n in FLOOR_SIZES], [
        ["bootstrap-t (two-sample)", "lognormal-3x"] + [pct(c) for c in two],
        ["bootstrap-t (one-sample, true mean)", "the sigma-0.75 sample alone"]
        + [pct(c) for c in one]]))


def seeds_table() -> None:
    rows = []
    # a is the better (less negative) viewpoint of each pair, smallest differences first
    pairs = [sorted(p, key=TABLE_III.get, reverse=True)
             for p in itertools.combinations(TABLE_III, 2)]
    pairs.sort(key=lambda p: TABLE_III[p[0]] - TABLE_III[p[1]])
    for va, vb in pairs:
        diff = TABLE_III[va] - TABLE_III[vb]
        cells = [str(seeds_needed(diff, sd, alpha=ALPHA, power=0.8)) for sd in SDS]
        rows.append([viewpoint_key(*va), viewpoint_key(*vb), f"{TABLE_III[va]:.2f}",
                     f"{TABLE_III[vb]:.2f}", f"{diff:+.2f}"] + cells)
    print("\n### Seeds per viewpoint to detect Table III differences "
          "(two-sided t, alpha 0.05, power 0.8)\n")
    print(markdown(["a", "b", "score a", "score b", "a - b"] + [f"sd={sd:g}" for sd in SDS],
                   rows))
    mdd = [f"{min_detectable_difference(4, sd, ALPHA, 0.8):.3f}" for sd in SDS]
    print("\nSmallest difference detectable with 80% power at n = 4 seeds per viewpoint: "
          + ", ".join(f"sd={sd:g}: {m}" for sd, m in zip(SDS, mdd, strict=True)))
    # Holm's first step tests the smallest p at alpha / 15: Bonferroni bounds that cost
    strict = ALPHA / math.comb(len(TABLE_III), 2)
    cells = ", ".join(f"sd={sd:g}: {seeds_needed(0.37, sd, alpha=strict)}" for sd in SDS)
    print(f"\nThe 0.37 difference at alpha = 0.05/15 = {strict:.4f} (all 15 pairs, "
          f"Bonferroni): {cells} seeds per viewpoint.")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sims", type=int, default=2000, help="simulated data sets per cell")
    # 999 rather than the library's 9999 keeps the run to minutes; the number of draws
    # moves an interval's end points by Monte Carlo noise, not its coverage.
    p.add_argument("--resamples", type=int, default=999, help="bootstrap/permutation draws")
    p.add_argument("--power-sims", type=int, default=4000, help="data sets per power cell")
    p.add_argument("--dunnett-sims", type=int, default=1000, help="data sets for Dunnett")
    p.add_argument("--seed", type=int, default=20240)
    args = p.parse_args(argv)
    gen = np.random.default_rng(args.seed)
    start = time.perf_counter()
    print("## vpopt.stats calibration\n")
    print(f"`python -P benchmarks/stats_calibration.py --sims {args.sims} --resamples "
          f"{args.resamples} --power-sims {args.power_sims} --dunnett-sims {args.dunnett_sims} "
          f"--seed {args.seed}`  ")
    print(f"machine: {cpu_model()}, {platform.machine()}, {os.cpu_count()} CPU(s), "
          f"{platform.system()}; "
          f"Python {platform.python_version()}, numpy {np.__version__}, scipy "
          f"{scipy.__version__}, statsmodels {statsmodels.__version__}")
    measured = coverage_tables(args, gen)
    verified_table(measured)
    null_tables(args, gen)
    floor_table(args, gen)
    seeds_table()
    # p(1-p) is the same for a 95% coverage and a 5% rejection rate.
    print(f"\nMonte Carlo SE with {args.sims} sims of a coverage near 95% (or a type-I "
          f"rate near 5%): {100 * math.sqrt(0.95 * 0.05 / args.sims):.2f} points.")
    print(f"\nruntime: {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
