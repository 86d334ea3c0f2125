"""The docs site's generated reference: every config field and every CLI flag is on it.

The pages are built from the dataclasses and argparse (``vpopt.docgen``); these tests
fail if a field or a flag would be missing, or a field has no help text to show.
"""

from __future__ import annotations

import argparse
import dataclasses

from vpopt.cli import COMMANDS, build_parser
from vpopt.docgen import PAGES, undocumented
from vpopt.docgen.cli_page import _subparsers
from vpopt.docgen.tables import sections_of
from vpopt.experiment.grid_config import GridConfig
from vpopt.objective.budget import PRESETS, Budget
from vpopt.scene import files as scene_files
from vpopt.study.config import StudyConfig


def _keys(cls: type) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)} - {"source_text", "source_path"}


def test_every_config_field_has_a_help_text():
    assert undocumented() == []


def test_every_study_and_grid_key_is_on_its_page():
    for page, cls in (("reference/study-file.md", StudyConfig),
                      ("reference/grid-file.md", GridConfig)):
        text = PAGES[page]()
        sections = sections_of(cls)
        for name in _keys(cls) - set(sections):
            assert f"| `{name}` |" in text, (page, name)
        for name, sub in sections.items():
            assert f"## `[{name}]`" in text, (page, name)
            if sub is not Budget:
                for key in _keys(sub):
                    assert f"| `{key}` |" in text, (page, name, key)


def test_every_budget_field_and_preset_is_on_the_budget_page():
    text = PAGES["reference/budgets.md"]()
    assert all(f"| `{f.name}` |" in text for f in dataclasses.fields(Budget))
    assert all(name in text.splitlines()[next(i for i, line in enumerate(text.splitlines())
                                              if line.startswith("| field"))]
               for name in PRESETS)


def test_every_scene_file_key_is_on_the_scene_page():
    text = PAGES["reference/scene-file.md"]()
    for section, keys in scene_files.SECTIONS.items():
        assert f"## `[{section}]`" in text
        assert all(f"| `{key}` |" in text for key in keys), section
    for name, keys in scene_files.LISTS.items():
        assert f"## `[[{name}]]`" in text and all(f"| `{k}` |" in text for k in keys)
    assert "(undocumented)" not in text


def test_every_cli_flag_is_on_the_cli_page():
    text = PAGES["reference/cli.md"]()
    subs = _subparsers(build_parser())
    for name in COMMANDS:
        assert f"## `vpopt {name}`" in text
        for action in subs[name]._actions:
            if action.help == argparse.SUPPRESS:
                continue
            shown = action.option_strings[0] if action.option_strings else action.dest
            assert f"`{shown}" in text, (name, shown)
