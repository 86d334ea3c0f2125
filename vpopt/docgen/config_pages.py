"""The study-file, grid-file, scene-file and budget reference pages.

Sections (``[search]``, ``[confirm]``, ...) are the config's dataclass-typed fields, so a
table added to a config appears here by itself; keys are each dataclass's fields, with
their types, defaults and help texts. Only the few keys a loader resolves itself (a
budget's ``preset``, a scene table's ``file``) are worded here, from the loaders' own
constants.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from vpopt.docgen.tables import (
    NO_HELP,
    cell,
    field_rows,
    first_paragraph,
    help_of,
    sections_of,
    table,
    toml_value,
    type_name,
)
from vpopt.objective.budget import PRESETS, Budget
from vpopt.scene.config import SceneConfig

GENERATED = ("*Generated at build time from the config dataclasses' field docs "
             "(`vpopt/docgen/`); `vpopt <command> --help` shows the same texts.*\n")


def _preset_rows(default: str) -> list[list[str]]:
    return [["preset", "str", toml_value(default),
             f"the budget preset the table starts from: {', '.join(PRESETS)} (see "
             "[Budgets](budgets.md)); every other key overrides that preset's field, "
             "and a changed preset is recorded as <preset>+custom"]]


def _scene_rows() -> list[list[str]]:
    return [["file", "str", "unset", "a scene file, scenes/NAME.toml, or a shipped scene's "
             "name (see [Scene file](scene-file.md)); the table's other keys override its "
             "fields"]]


def _section(name: str, cls: type, instance: Any) -> str:
    if cls is Budget:
        rows = _preset_rows(instance.name.split("+")[0])
        body = (table(rows) + "\nand any field of a budget, by name, as listed in "
                "[Budgets](budgets.md) (the default is the preset's value).\n")
    elif cls is SceneConfig:
        body = table(_scene_rows() + field_rows(SceneConfig))
    else:
        body = table(field_rows(cls, defaults=instance))
    return f"## `[{name}]`\n\n{first_paragraph(cls)}\n\n{body}"


def _config_page(title: str, cls: type, module: Any, shorthand: dict[str, str]) -> str:
    instance = cls()
    sections = sections_of(cls)
    from vpopt.experiment.files import LOADER_KEYS

    top = field_rows(cls, skip=tuple(sections) + tuple(LOADER_KEYS), defaults=instance)
    parts = [f"# {title}\n", GENERATED, f"{first_paragraph(module)}\n",
             "Unknown keys, wrong types and out-of-range values are refused before "
             "anything runs, with a message naming the key, the value and what is "
             "allowed.\n", "## Top-level keys\n", table(top)]
    if shorthand:
        parts.append("Shorthands: " + "; ".join(
            f'`{sec} = "..."` is `[{sec}] {key} = "..."`' for sec, key in shorthand.items())
            + ".\n")
    parts += [_section(name, sub, getattr(instance, name)) for name, sub in sections.items()]
    return "\n".join(parts)


def study_file_page() -> str:
    from vpopt.study import config as study_config

    return _config_page("Study file", study_config.StudyConfig, study_config,
                        study_config._SHORTHAND)


def grid_file_page() -> str:
    from vpopt.experiment import grid_config

    return _config_page("Grid file", grid_config.GridConfig, grid_config,
                        {"budget": "preset", "scene": "file"})


def budget_page() -> str:
    fields = dataclasses.fields(Budget)
    rows = [[f.name, type_name(f.type), *(toml_value(getattr(p, f.name))
                                          for p in PRESETS.values()), help_of(f)]
            for f in fields]
    header = ("field", "type", *PRESETS, "what it is")
    return "\n".join([
        "# Budgets\n", GENERATED, f"{first_paragraph(Budget)} A study or grid file picks a "
        "preset with `[budget] preset = \"NAME\"` (or `budget = \"NAME\"`) and overrides "
        "any field below in the same table.\n", table(rows, header)])


def _scene_key_rows(section: str, keys: dict[str, tuple[str, type]]) -> list[list[str]]:
    from vpopt.scene.files import KEY_HELP, LOADER_KEYS
    from vpopt.scene.parts import CameraRegion

    scene_fields = {f.name: f for f in dataclasses.fields(SceneConfig)}
    region_fields = {f.name: f for f in dataclasses.fields(CameraRegion)}
    rows = []
    for key, (field_name, expected) in keys.items():
        dotted = f"{section}.{key}"
        if section == "camera_region":
            f = region_fields[field_name]
            help_text, default = help_of(f), toml_value(getattr(CameraRegion(), key))
        elif dotted in LOADER_KEYS:
            help_text, default = KEY_HELP.get(dotted, NO_HELP), "unset"
        else:
            f = scene_fields[field_name]
            help_text = help_of(f)
            default = toml_value(getattr(SceneConfig(), field_name))
        rows.append([key, expected.__name__, default, help_text])
    return rows


def scene_file_page() -> str:
    from vpopt.scene import files
    from vpopt.scene.parts import Obstacle, Target
    from vpopt.scene.regions import TargetRegion

    scene_fields = {f.name: f for f in dataclasses.fields(SceneConfig)}
    top = [[key, kind.__name__, toml_value(getattr(SceneConfig(), key, None))
            if key in scene_fields else "unset",
            help_of(scene_fields[key]) if key in scene_fields
            else files.KEY_HELP.get(key, NO_HELP)] for key, kind in files.TOP_LEVEL.items()]
    parts = ["# Scene file\n", GENERATED, f"{first_paragraph(files)}\n",
             "A key the file leaves out takes `SceneConfig`'s default, shown below.\n",
             "## Top-level keys\n", table(top)]
    for section, keys in files.SECTIONS.items():
        parts += [f"## `[{section}]`\n", table(_scene_key_rows(section, keys))]
    for name, cls in (("targets", Target), ("target_regions", TargetRegion),
                      ("obstacles", Obstacle)):
        if tuple(f.name for f in dataclasses.fields(cls)) != tuple(files.LISTS[name]):
            raise ValueError(f"scene file [[{name}]] keys {files.LISTS[name]} are not "
                             f"{cls.__name__}'s fields: document the difference")
        parts += [f"## `[[{name}]]`\n", f"{first_paragraph(cls)} One table per entry.\n",
                  table(field_rows(cls))]
    from vpopt.scene.truth import WrittenTruth

    parts += ["## `[known_truth]`\n", f"{first_paragraph(WrittenTruth)} Optional; not part "
              "of the run key (`vpopt.scene.truth`).\n", table(field_rows(WrittenTruth))]
    return "\n".join(parts)


def undocumented() -> list[str]:
    """``Class.field`` of every config field the reference would show without a help text."""
    from vpopt.experiment import grid_config
    from vpopt.scene.parts import CameraRegion, Obstacle, Target
    from vpopt.scene.regions import TargetRegion
    from vpopt.scene.truth import WrittenTruth
    from vpopt.study import config as study_config

    classes = {Budget, SceneConfig, CameraRegion, Obstacle, Target, TargetRegion,
               WrittenTruth}
    for top in (study_config.StudyConfig, grid_config.GridConfig):
        classes.add(top)
        classes.update(sections_of(top).values())
    missing = []
    for cls in sorted(classes, key=lambda c: c.__name__):
        skip = set(sections_of(cls))
        missing += [f"{cls.__name__}.{f.name}" for f in dataclasses.fields(cls)
                    if f.name not in skip and help_of(f) == NO_HELP]
    return missing


__all__ = ["budget_page", "cell", "grid_file_page", "scene_file_page", "study_file_page",
           "undocumented"]
