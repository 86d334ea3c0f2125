"""The docs site's reference pages, generated from the code so that they cannot drift.

Every study-file, grid-file and scene-file key comes from the config dataclasses' field
docs (:func:`vpopt.config.doc`), every CLI flag from ``vpopt.cli.build_parser``; nothing
here documents a field or a flag by hand. :data:`PAGES` maps each page's path under
``docs/`` to the function that writes it; ``vpopt/docgen/hook.py`` (a MkDocs hook) adds
them to the site at build time, and ``python -m vpopt.docgen DIR`` writes them to a
folder to read without MkDocs. A field without a help text is listed by
:func:`undocumented` and fails the site's strict build.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from vpopt.docgen.cli_page import cli_page
from vpopt.docgen.config_pages import (
    budget_page,
    grid_file_page,
    scene_file_page,
    study_file_page,
    undocumented,
)

PAGES: dict[str, Callable[[], str]] = {
    "reference/study-file.md": study_file_page,
    "reference/grid-file.md": grid_file_page,
    "reference/scene-file.md": scene_file_page,
    "reference/budgets.md": budget_page,
    "reference/cli.md": cli_page,
}

__all__ = ["PAGES", "undocumented", "write_pages"]


def write_pages(folder: str | Path) -> list[Path]:
    """Write every generated page under ``folder``; the paths written."""
    out = []
    for rel, make in PAGES.items():
        path = Path(folder) / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(make(), encoding="utf-8")
        out.append(path)
    return out

