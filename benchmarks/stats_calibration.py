"""Calibration of vpopt.stats: measured coverage and type-I error, printed as markdown.

    python benchmarks/stats_calibration.py [--sims 2000] [--resamples 1999] [--seed 20240]

Prints, for the tables in docs/statistics.md:

1. coverage of each mean interval (t, BCa, percentile) x distribution x n;
2. coverage of each difference interval (Welch, BCa, percentile), b at twice a's scale;
3. the smallest n from which each method's Gaussian coverage is within the tolerance,
   next to ``vpopt.stats.VERIFIED_MIN_N`` (which drives the ``warning`` fields);
4. type-I error of each test under the null x scenario x n;
5. family-wise error over 6 equal viewpoints (pairwise Welch with/without Holm, Dunnett);
6. seeds per viewpoint needed to detect the paper's Table III differences.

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

from vpopt.stats import (
    COVERAGE_TOLERANCE,
    VERIFIED_MIN_N,
    min_detectable_difference,
    seeds_needed,
    viewpoint_key,
)
from vpopt.stats import calibration as cal

SIZES = (2, 4, 8, 16, 32)
NULL_SIZES = (4, 8, 16)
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
            rows.append([method, dist] + [pct(cells[n]) for n in SIZES])
        print(f"\n### Coverage (%) of nominal 95% intervals for the {kind}\n")
        print(markdown(["method", "distribution"] + [f"n={n}" for n in SIZES], rows))
    return measured


def verified_table(measured) -> None:
    rows = []
    for (kind, method, dist), cells in measured.items():
        if dist != "gaussian":
            continue
        ok = [abs(cells[n] - NOMINAL) <= COVERAGE_TOLERANCE for n in SIZES]
        # smallest n from which every larger measured n is within tolerance
        first = next((n for i, n in enumerate(SIZES) if all(ok[i:])), None)
        const = VERIFIED_MIN_N[kind].get(method)
        agree = "yes" if first == const else "NO: update VERIFIED_MIN_N"
        rows.append([kind, method, str(first or f">{SIZES[-1]}"), str(const), agree])
    print(f"\n### Smallest verified n (Gaussian, within {100 * COVERAGE_TOLERANCE:g} points)\n")
    print(markdown(["interval", "method", "measured", "VERIFIED_MIN_N", "agrees"], rows))


def null_tables(args, gen) -> None:
    rows = []
    for test, scenario in itertools.product(cal.NULL_TESTS, cal.NULL_SCENARIOS):
        cells = [cal.type_one_error(test, n, scenario, n_sims=args.sims, alpha=ALPHA,
                                    n_resamples=args.resamples, rng=gen) for n in NULL_SIZES]
        rows.append([test, scenario] + [pct(c) for c in cells])
    print(f"\n### Type-I error (%) at alpha = {ALPHA:g}, n runs per viewpoint\n")
    print(markdown(["test", "null scenario"] + [f"n={n}" for n in NULL_SIZES], rows))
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
    # 1999 rather than the library's 9999 keeps the run to minutes; the number of draws
    # moves an interval's end points by Monte Carlo noise, not its coverage.
    p.add_argument("--resamples", type=int, default=1999, help="bootstrap/permutation draws")
    p.add_argument("--dunnett-sims", type=int, default=1000, help="data sets for Dunnett")
    p.add_argument("--seed", type=int, default=20240)
    args = p.parse_args(argv)
    gen = np.random.default_rng(args.seed)
    start = time.perf_counter()
    print("## vpopt.stats calibration\n")
    print(f"`python benchmarks/stats_calibration.py --sims {args.sims} --resamples "
          f"{args.resamples} --dunnett-sims {args.dunnett_sims} --seed {args.seed}`  ")
    print(f"machine: {platform.machine()}, {os.cpu_count()} CPU(s), {platform.system()}; "
          f"Python {platform.python_version()}, numpy {np.__version__}, scipy "
          f"{scipy.__version__}, statsmodels {statsmodels.__version__}")
    measured = coverage_tables(args, gen)
    verified_table(measured)
    null_tables(args, gen)
    seeds_table()
    # p(1-p) is the same for a 95% coverage and a 5% rejection rate.
    print(f"\nMonte Carlo SE with {args.sims} sims of a coverage near 95% (or a type-I "
          f"rate near 5%): {100 * math.sqrt(0.95 * 0.05 / args.sims):.2f} points.")
    print(f"\nruntime: {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
