"""``vpopt`` command line: a table of subcommands, each a module with two functions.

Each entry of ``COMMANDS`` names a module that defines ``add_arguments(parser)`` and
``run(args) -> int``. Modules are imported only for the command being run (and for
``--help``), so ``vpopt render`` never imports torch. A ``ValueError`` (bad input)
becomes a one-line ``vpopt: error: ...`` on stderr and exit status 2; Ctrl-C exits 130.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

#: name -> (module, one-line summary)
COMMANDS: dict[str, tuple[str, str]] = {
    "render": ("vpopt.scene.cli", "render a viewpoint (or the paper's six) to PNG"),
    "evaluate": ("vpopt.objective.cli", "score one viewpoint with the world-model pipeline"),
    "study": ("vpopt.search.cli", "search the viewpoint sphere with Optuna (the main job)"),
    "grid": ("vpopt.report.grid_cli", "run a fixed grid of viewpoints (the paper's Table III)"),
    "report": ("vpopt.report.cli", "export tables, plots and HTML for a study or grid"),
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vpopt", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, summary) in COMMANDS.items():
        p = sub.add_parser(name, help=summary, description=summary)
        if only is None or only == name:
            importlib.import_module(module_name).add_arguments(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if a in COMMANDS), None)
    parser = build_parser(only=command)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    module = importlib.import_module(COMMANDS[args.command][0])
    try:
        return int(module.run(args) or 0)
    except ValueError as exc:
        print(f"vpopt {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"vpopt {args.command}: interrupted; completed work is saved", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
