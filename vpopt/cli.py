"""``vpopt`` command line: a table of subcommands, each a module with two functions.

Each entry of ``COMMANDS`` names a module that defines ``add_arguments(parser)`` and
``run(args) -> int``. Modules are imported only for the command being run (and for
``--help``), so ``vpopt render`` never imports torch. Failures never show a traceback:
a ``ValueError`` (bad input) becomes one line ``vpopt <command>: error: ...`` on stderr
and exit status 2, an ``OSError`` (a path that cannot be read or written) one line and
status 2, anything else one line and status 1 (``VPOPT_TRACEBACK=1`` shows the
traceback); a reader that closes the pipe early (``| head``) ends it quietly with status
141, as a shell's own tools do; Ctrl-C exits 130. SIGTERM (``kill PID``, ``docker stop``,
a batch scheduler's end of job) is handled like Ctrl-C, so the same clean-up runs (a
study re-queues its interrupted trial and stops its worker processes), and exits 143.
``DESCRIPTION`` is what ``vpopt --help`` opens with.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence

DESCRIPTION = """\
vpopt chooses a camera viewpoint for teleoperating a robot arm without human subject
experiments: a World-Models agent learns a reaching task from each candidate viewpoint's
images, and the viewpoint it learns best from is the answer, with confidence intervals
and tests. Start with `vpopt study studies/demo.toml`, then `vpopt report reports/demo`."""

#: name -> (module, one-line summary)
COMMANDS: dict[str, tuple[str, str]] = {
    "render": ("vpopt.scene.cli", "render a viewpoint (or the paper's six) to PNG"),
    "evaluate": ("vpopt.objective.cli", "score one viewpoint with the world-model pipeline"),
    "study": ("vpopt.study.cli", "search the viewpoint sphere with Optuna (the main job)"),
    "status": ("vpopt.study.status", "show where a study stands (trials, compute, race)"),
    "grid": ("vpopt.grid_cli", "run a fixed grid of viewpoints (the paper's Table III)"),
    "report": ("vpopt.report.cli", "export tables, plots and HTML for a study or grid"),
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vpopt", description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, summary) in COMMANDS.items():
        p = sub.add_parser(name, help=summary, description=summary)
        if only is None or only == name:
            importlib.import_module(module_name).add_arguments(p)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Ctrl-C would be so every interrupt handler sees it.

    A ``KeyboardInterrupt`` subclass on purpose: Optuna fails and the trial loop re-queues
    an interrupted trial, and joblib stops its workers, on ``KeyboardInterrupt``.
    """


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated(f"signal {signum}")


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` inside; the previous handler is restored after.

    Left alone when someone else already handles SIGTERM, or off the main thread (where
    Python cannot set signal handlers).
    """
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGTERM) != signal.SIG_DFL):
        yield
        return
    signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _os_error(exc: OSError) -> str:
    if exc.filename and exc.strerror:
        return f"{exc.filename}: {exc.strerror}"
    return str(exc)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; every exit, ``--help``'s and argparse's own included, goes through
    the broken-pipe handling here (Python's documented recipe: flush stdout inside the
    handler, then point stdout at devnull so the interpreter's final flush is silent)."""
    try:
        try:
            status = _main(argv)
        except SystemExit:  # argparse: --help (0) and usage errors (2)
            sys.stdout.flush()
            raise
        sys.stdout.flush()
        return status
    except BrokenPipeError:  # the reader left (`vpopt status ... | head`): not vpopt's error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no flush error at exit
        return 141


def _main(argv: Sequence[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if a in COMMANDS), None)
    parser = build_parser(only=command)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    module = importlib.import_module(COMMANDS[args.command][0])
    try:
        with _sigterm_as_interrupt():
            return int(module.run(args) or 0)
    except ValueError as exc:
        return _fail(args.command, str(exc), 2)
    except BrokenPipeError:  # handled by main, not reported as a path's error below
        raise
    except OSError as exc:  # a path that cannot be read or written
        return _fail(args.command, _os_error(exc), 2)
    except KeyboardInterrupt as exc:
        how = "terminated" if isinstance(exc, Terminated) else "interrupted"
        print(f"vpopt {args.command}: {how}; completed work is saved", file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130
    except Exception as exc:  # noqa: BLE001 - one line, never a traceback (module doc)
        if os.environ.get("VPOPT_TRACEBACK"):
            raise
        return _fail(args.command, f"{type(exc).__name__}: {exc} (VPOPT_TRACEBACK=1 shows "
                     "where)", 1)


def _fail(command: str, message: str, status: int) -> int:
    """Print ``message`` as one line on stderr and return ``status``."""
    line = " ".join(str(message).split())
    print(f"vpopt {command}: error: {line}", file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
