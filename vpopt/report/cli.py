"""``vpopt report reports/<name> [--format md,html,csv,json,tex]``: export a report.

Works on a study's directory (``vpopt study``: runs.csv, curves.csv, best.json,
study.db) and on a grid's (``vpopt grid``: runs.csv, curves.csv, grid.json). The work is
:func:`vpopt.report.build.build_report`; this module only reads flags, so ``--help`` is
instant.
"""

from __future__ import annotations

import argparse

from vpopt.stats.choices import CORRECTIONS, DEFAULT_TEST, TESTS

EPILOG = """\
Writes into the report directory: summary.md, summary.html (self-contained, opens from
disk), viewpoints.csv/json, comparisons.csv, table.tex and plots/*.png|svg.
  vpopt report reports/table3-quick
  vpopt report reports/demo --format md,csv --no-renders
A study's trials also open in optuna-dashboard:
  optuna-dashboard sqlite:///reports/<study>/study.db
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = EPILOG
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument("report_dir", help="reports/<name>: a study's or a grid's directory")
    parser.add_argument("--format", default="md,html,csv,json,tex",
                        help="comma-separated formats: md, html, csv, json, tex (default: all)")
    parser.add_argument("--test", choices=TESTS,
                        help=f"two-viewpoint test (default: the grid file's, else {DEFAULT_TEST})")
    parser.add_argument("--correction", choices=CORRECTIONS,
                        help="multiple-comparison correction (default: holm)")
    parser.add_argument("--alpha", type=float, help="significance level (default 0.05)")
    parser.add_argument("--no-renders", action="store_true",
                        help="leave out the rendered camera views (no PyBullet needed)")
    parser.add_argument("--no-plots", action="store_true", help="tables only, no plots")


def _spec(args: argparse.Namespace, directory: str):
    """The statistics settings: the report's own (grid file), then the flags."""
    import dataclasses

    from vpopt.report.analysis import stats_spec_of
    from vpopt.report.data import load_report

    spec = stats_spec_of(load_report(directory))
    changes = {k: v for k, v in (("test", args.test), ("correction", args.correction),
                                 ("alpha", args.alpha)) if v is not None}
    return dataclasses.replace(spec, **changes) if changes else spec


def run(args: argparse.Namespace) -> int:
    from vpopt.report.build import build_report, parse_formats

    formats = parse_formats(args.format)
    written = build_report(args.report_dir, formats, stats=_spec(args, args.report_dir),
                           renders=not args.no_renders, plots=not args.no_plots)
    for path in written.main_files():
        print(path)
    if written.plots:
        print(f"{written.directory / 'plots'}: {', '.join(sorted(written.plots))}")
    for note in written.notes:
        print(f"note: {note}")
    return 0
