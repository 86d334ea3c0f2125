"""``vpopt grid GRID.toml [flags]``: run a fixed grid of viewpoints, then report on it.

This module maps flags onto :class:`~vpopt.experiment.grid_config.GridConfig`; the work is
:func:`vpopt.experiment.grid.run_grid` and then :func:`vpopt.report.build.build_report`.
Importing it is cheap (no torch, no Optuna), so ``--help`` and bad grid files answer at
once. It lives at the top of the package, not in ``vpopt.experiment``, because it uses both
the experiment layer and the report layer above it.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from vpopt.experiment.grid_config import load_grid
from vpopt.objective.budget import PRESETS

EPILOG = """\
Runs every (viewpoint, seed) pair of the grid in --n-jobs processes. Every run is cached
under --runs-dir: re-running the same command recomputes nothing and a killed grid
resumes. Results: reports/<name>/runs.csv, curves.csv, grid.json, then the report
(summary.md, summary.html, table.tex, viewpoints.csv/json, comparisons.csv, plots/),
which `vpopt report reports/<name>` rebuilds at any time.
  vpopt grid studies/table3-quick.toml           # the paper's grid, quick budget
  vpopt grid studies/table3.toml --seeds 8       # paper budget, 8 seeds per viewpoint
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = EPILOG
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument("grid_file", help="the grid's TOML file (see studies/table3.toml)")
    parser.add_argument("--seeds", type=int, help="runs (seeds) per viewpoint")
    parser.add_argument("--n-jobs", type=int, help="processes over all runs (-1: all cores)")
    parser.add_argument("--budget", help=f"budget preset ({', '.join(PRESETS)}); replaces "
                        "the file's [budget] table")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="run every run on the "
                        "dask.distributed cluster at ADDRESS (tcp://host:8786); sets "
                        "[compute] backend = \"dask\"")
    parser.add_argument("--runs-dir", help="the objective's run cache (default: runs)")
    parser.add_argument("--reports-dir", help="folder of reports/<name>/ (default: reports)")
    parser.add_argument("--name", help="grid name (default: the file's name or stem)")
    parser.add_argument("--format", default="md,html,csv,json,tex",
                        help="report formats (default: md,html,csv,json,tex)")
    parser.add_argument("--no-report", action="store_true",
                        help="only run the grid and write its tables")
    parser.add_argument("--no-renders", action="store_true",
                        help="report without the rendered camera views")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The flags that were given, as ``load_grid`` overrides."""
    return {"seeds": args.seeds, "n_jobs": args.n_jobs, "budget": args.budget,
            "runs_dir": args.runs_dir, "reports_dir": args.reports_dir, "name": args.name,
            "scheduler": args.scheduler}


def run(args: argparse.Namespace) -> int:
    config = load_grid(args.grid_file, overrides(args))
    from vpopt.report.build import parse_formats

    formats = parse_formats(args.format)  # a bad --format fails before the runs
    from vpopt.experiment.grid import run_grid  # heavy imports only once the file is valid

    result = run_grid(config, progress=not args.no_progress)
    print(f"grid {result.name}: {result.n_runs - len(result.failures)}/{result.n_runs} runs "
          f"({result.n_computed} computed, {result.n_cached} from the cache)")
    if result.note:
        print(f"note: {result.note}")
    print(f"tables: {result.runs_csv}, {result.curves_csv}")
    for failure in result.failures:
        vp = failure["viewpoint"]
        print(f"failed: theta={vp['theta']:g} phi={vp['phi']:g} seed {failure['seed']}: "
              f"{failure['error']}", file=sys.stderr)
    if not args.no_report and result.records:
        from vpopt.report.build import build_report

        written = build_report(config.report_dir, formats, stats=config.stats,
                               renders=not args.no_renders)
        print(f"report: {', '.join(str(p) for p in written.main_files())}")
    if result.failures:
        print(f"vpopt grid: error: {len(result.failures)} run(s) failed; re-run the same "
              "command to retry them (completed runs are kept)", file=sys.stderr)
        return 1
    return 0
