"""The CLI reference page: every subcommand and flag, read from ``vpopt.cli.build_parser``."""

from __future__ import annotations

import argparse

from vpopt.docgen.tables import cell


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _flag(action: argparse.Action) -> str:
    if not action.option_strings:
        return action.metavar or action.dest
    names = ", ".join(action.option_strings)
    if action.nargs == 0:
        return names
    metavar = action.metavar or action.dest.upper()
    if isinstance(metavar, tuple):
        metavar = " ".join(metavar)
    return f"{names} {metavar}"


def _default(action: argparse.Action) -> str:
    if action.nargs == 0 or action.default in (None, argparse.SUPPRESS):
        return ""
    return f"`{action.default}`" if action.default != "" else '`""`'


def _choices(action: argparse.Action) -> str:
    return ", ".join(str(c) for c in action.choices) if action.choices else ""


def flag_rows(parser: argparse.ArgumentParser) -> list[list[str]]:
    """``[flag, default, choices, help]`` per argument of ``parser``, help expanded."""
    formatter = parser._get_formatter()
    rows = []
    for action in parser._actions:
        if action.help == argparse.SUPPRESS or isinstance(action,
                                                          argparse._SubParsersAction):
            continue
        text = formatter._expand_help(action) if action.help else ""
        rows.append([_flag(action), _default(action), _choices(action), text])
    return rows


def _command_section(name: str, parser: argparse.ArgumentParser) -> str:
    lines = [f"## `vpopt {name}`\n", f"{parser.description or ''}\n", "```text",
             parser.format_usage().strip(), "```\n",
             "| argument | default | choices | what it does |", "|---|---|---|---|"]
    for flag, default, choices, text in flag_rows(parser):
        lines.append(f"| `{flag}` | {default} | {cell(choices)} | {cell(text)} |")
    if parser.epilog:
        lines += ["", "```text", parser.epilog.strip(), "```"]
    return "\n".join(lines) + "\n"


def cli_page() -> str:
    from vpopt.cli import COMMANDS, DESCRIPTION, build_parser

    top = build_parser(only=None)
    subs = _subparsers(top)
    parts = ["# Command line\n",
             "*Generated at build time from `vpopt.cli.build_parser` (argparse): each "
             "section is that command's `--help`.*\n", f"{DESCRIPTION}\n",
             "Exit status: 0 done; 1 an unexpected failure (one line; `VPOPT_TRACEBACK=1` "
             "shows the traceback); 2 bad input or a path that cannot be read or written; "
             "130 Ctrl-C; 141 the reader closed the pipe (`| head`); 143 SIGTERM.\n",
             "| command | what it does |", "|---|---|"]
    parts += [f"| [`vpopt {name}`](#vpopt-{name}) | {cell(summary)} |"
              for name, (_, summary) in COMMANDS.items()]
    parts.append("")
    parts += [_command_section(name, subs[name]) for name in COMMANDS]
    return "\n".join(parts)
