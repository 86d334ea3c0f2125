"""Markdown tables of dataclass fields: key, type, default and the field's own help text."""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

NO_HELP = "(undocumented)"


def cell(text: Any) -> str:
    """``text`` as one Markdown table cell: one line, pipes and angle brackets escaped."""
    text = " ".join(str(text).split()).replace("|", "\\|")
    return text.replace("<", "&lt;").replace(">", "&gt;")


def toml_value(value: Any) -> str:
    """A default as it would be written in a TOML file."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "unset"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, tuple | list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if dataclasses.is_dataclass(value):
        return "a table"
    return repr(value)


def type_name(hint: Any) -> str:
    """``int``, ``tuple[float, float]``, ``float | None``: a type as a reader writes it."""
    if isinstance(hint, type) and not typing.get_args(hint):
        return hint.__name__
    return str(hint).replace("typing.", "").replace("NoneType", "None")


def default_of(f: dataclasses.Field) -> Any:
    """A field's default value (its factory called), or ``dataclasses.MISSING``."""
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def help_of(f: dataclasses.Field) -> str:
    return f.metadata.get("help", "") or NO_HELP


def sections_of(cls: type) -> dict[str, type]:
    """The fields of ``cls`` that are dataclasses themselves: a file's ``[tables]``."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)
            if isinstance(hints[f.name], type) and dataclasses.is_dataclass(hints[f.name])}


def field_rows(cls: type, *, skip: tuple[str, ...] = (), defaults: Any = None,
               rename: dict[str, str] | None = None) -> list[list[str]]:
    """``[key, type, default, help]`` per field of ``cls`` (``defaults``: an instance whose
    values are the defaults shown, for a config whose defaults are not the class's)."""
    hints = typing.get_type_hints(cls)
    rows = []
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        value = getattr(defaults, f.name) if defaults is not None else default_of(f)
        shown = "required" if value is dataclasses.MISSING else toml_value(value)
        rows.append([(rename or {}).get(f.name, f.name), type_name(hints[f.name]), shown,
                     help_of(f)])
    return rows


def table(rows: list[list[str]], header: tuple[str, ...] = ("key", "type", "default",
                                                             "what it is")) -> str:
    """A Markdown table; the key column in code spans."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for key, *rest in rows:
        lines.append("| " + " | ".join([f"`{key}`"] + [cell(c) for c in rest]) + " |")
    return "\n".join(lines) + "\n"


def first_paragraph(obj: Any) -> str:
    """The first paragraph of ``obj``'s docstring, on one line."""
    doc = (obj.__doc__ or "").strip().split("\n\n")[0]
    return " ".join(doc.split())
