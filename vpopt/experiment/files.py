"""The core of the study and grid file loaders (``vpopt study`` / ``vpopt grid``).

Both files are one TOML table of top-level keys plus named sub-tables (``[budget]``,
``[scene]``, ...). :func:`load_config` reads a file, merges command-line flags into it
(:func:`apply_overrides`) and builds the config dataclass with :func:`build_config`, which
validates every key: unknown keys, wrong types and out-of-range values raise
``ValueError`` naming the key, the value and what is allowed, before anything runs.
:func:`check_common` holds the checks both configs share, :func:`seed_list` the run-seed
list both derive from ``root_seed``. This module imports neither torch nor Optuna.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vpopt.config import doc, read_toml, replace_checked
from vpopt.experiment.compute import ComputeConfig
from vpopt.objective.base import DEFAULT_OBJECTIVE, RunSpec
from vpopt.objective.budget import Budget, get_budget
from vpopt.scene.config import SceneConfig

NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
OBJECTIVE = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")
#: Set by the loader, never by the file.
LOADER_KEYS = ("source_text", "source_path")


def require(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(message)


def seed_list(root_seed: int, n: int) -> list[int]:
    """The first ``n`` run seeds of ``root_seed``, shared by every viewpoint (pairing).

    ``SeedSequence.generate_state`` is prefix-stable: asking for more seeds later extends
    the list without changing the seeds already used, so a grid's and a study's runs with
    one root seed share seeds.
    """
    state = np.random.SeedSequence([int(root_seed), 0]).generate_state(int(n))
    return [int(s) for s in state]


@dataclass(frozen=True)
class ExperimentConfig:
    """The fields study and grid files share; :meth:`run_spec` is what a run needs of them."""

    name: str = doc("name: the Optuna study (studies) and reports/<name>/", default="study")
    objective: str = doc("module:attribute naming a vpopt.objective.Objective (or a "
                         "function with the signature of vpopt.objective:evaluate)",
                         default=DEFAULT_OBJECTIVE)
    root_seed: int = doc("seeds the run-seed list (the same list for studies and grids)",
                         default=0)
    n_jobs: int = doc("processes running seeds in parallel (-1: all cores)", default=1)
    runs_dir: str = doc("folder the objective caches its runs in", default="runs")
    reports_dir: str = doc("folder of reports/<name>/", default="reports")
    budget: Budget = field(default_factory=lambda: get_budget("quick"))
    scene: SceneConfig = field(default_factory=SceneConfig)
    compute: ComputeConfig = field(default_factory=ComputeConfig)
    source_text: str = doc("the file's text (provenance)", default="")
    source_path: str = doc("the file's path (provenance)", default="")

    def __post_init__(self) -> None:
        check_common(self)

    @property
    def report_dir(self) -> Path:
        return Path(self.reports_dir) / self.name

    def run_spec(self) -> RunSpec:
        """The frozen ``RunSpec`` every run of this study or grid is computed with."""
        return RunSpec(objective=self.objective, budget=self.budget, scene=self.scene,
                       runs_dir=self.runs_dir)


def check_common(config: Any) -> None:
    """The checks of ``name``, ``objective``, ``n_jobs`` and ``root_seed`` both files share."""
    require(bool(NAME.match(config.name)), "name must be letters, digits, '_', '.', '-' "
            f"(a folder name), got {config.name!r}")
    require(bool(OBJECTIVE.match(config.objective)),
            f"objective must be 'package.module:attribute', got {config.objective!r}")
    require(isinstance(config.n_jobs, int) and (config.n_jobs >= 1 or config.n_jobs == -1),
            f"n_jobs must be >= 1 or -1 (all cores), got {config.n_jobs!r}")
    require(config.root_seed >= 0, f"root_seed must be >= 0, got {config.root_seed!r}")


def scene_section(values: dict[str, Any], radius_home: str) -> SceneConfig:
    """The ``[scene]`` table: SceneConfig fields, or ``file = "scenes/NAME.toml"`` (also
    written ``scene = "scenes/NAME.toml"``, or a shipped name such as ``"occluded"``) with
    any field overrides beside it. The file is validated (``vpopt.scene.files``)."""
    values = dict(values)
    path = values.pop("file", None)
    if path is None:
        return build_section(SceneConfig, "scene", values, radius_home)
    from vpopt.scene.files import load_scene

    require(isinstance(path, str), f"scene must be a scene file path, got {path!r}")
    try:
        scene = load_scene(path)
    except ValueError as exc:
        raise ValueError(f"[scene] {exc}") from None
    if not values:
        return scene
    try:
        return replace_checked(scene, values)
    except ValueError as exc:
        raise ValueError(f"[scene] {exc}") from None


def build_section(cls: type, section: str, values: dict[str, Any], radius_home: str) -> Any:
    """``cls()`` with ``values`` of the ``[section]`` table, errors prefixed ``[section]``.

    ``radius_home`` says where the radius goes: it is part of the viewpoint, not the scene.
    """
    if cls is SceneConfig and "radius" in values:
        raise ValueError("[scene] has no key 'radius': the radius is part of the viewpoint, "
                         f"put it in {radius_home}")
    try:
        return replace_checked(cls(), values)
    except ValueError as exc:
        text = str(exc)
        raise ValueError(text if text.startswith(f"{section}.") else f"[{section}] {text}"
                         ) from None


def _table(data: dict[str, Any], key: str, shorthand: str | None) -> dict[str, Any]:
    value = data.pop(key, {})
    if shorthand is not None and isinstance(value, str):
        return {shorthand: value}
    require(isinstance(value, dict), f"[{key}] must be a table, got {value!r}")
    return dict(value)


def build_config(cls: type, data: dict[str, Any], *, kind: str, default_name: str,
                 sections: dict[str, Callable[[dict[str, Any]], Any]],
                 shorthand: dict[str, str]) -> Any:
    """A validated ``cls`` from a parsed file: top-level keys plus built ``sections``.

    ``shorthand`` maps a section to the key a bare string stands for (``budget = "quick"``
    is ``[budget] preset = "quick"``).
    """
    data = dict(data)
    tables = {key: _table(data, key, shorthand.get(key)) for key in sections}
    data.setdefault("name", default_name)
    allowed = sorted({f.name for f in dataclasses.fields(cls)} - set(sections)
                     - set(LOADER_KEYS))
    for key in data:
        require(key in allowed, f"unknown {kind} key {key!r}; allowed: {', '.join(allowed)}")
    nested = {key: build(tables[key]) for key, build in sections.items()}
    return dataclasses.replace(replace_checked(cls(), data), **nested)


def compute_section(values: dict[str, Any]) -> ComputeConfig:
    """The ``[compute]`` table (:class:`~vpopt.experiment.compute.ComputeConfig`)."""
    return build_section(ComputeConfig, "compute", values, "")


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any], *,
                    table_keys: dict[str, tuple[str, str]] | None = None,
                    renames: dict[str, str] | None = None,
                    shorthand: dict[str, str] | None = None) -> dict[str, Any]:
    """Merge command-line flags into a parsed file (``None`` means not given).

    ``budget`` (a preset name) replaces the whole ``[budget]`` table; ``scheduler`` (an
    address) sets ``[compute] backend = "dask"`` and its scheduler; a flag in
    ``table_keys`` sets one key of a table (``{"storage": ("storage", "url")}``); others
    set a top-level key, renamed by ``renames``.
    """
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for key, value in overrides.items():
        if value is None:
            continue
        if key == "budget":
            data["budget"] = {"preset": value}
        elif key == "scheduler":
            current = data.get("compute", {})
            if isinstance(current, dict):  # anything else is reported by build_config
                data["compute"] = {**current, "backend": "dask", "scheduler": value}
        elif key in (table_keys or {}):
            table, sub = (table_keys or {})[key]
            current = data.get(table, {})
            if isinstance(current, str) and table in (shorthand or {}):
                current = {(shorthand or {})[table]: current}
            if isinstance(current, dict):  # anything else is reported by build_config
                data[table] = {**current, sub: value}
        else:
            data[(renames or {}).get(key, key)] = value
    return data


def load_config(path: str | Path, kind: str, overrides: dict[str, Any] | None,
                merge: Callable[[dict[str, Any], dict[str, Any]], dict[str, Any]],
                build: Callable[..., Any]) -> Any:
    """Read ``path``, ``merge`` the given flags into it, ``build(data, default_name=stem)``.

    ``ValueError`` names the file (and the flags, if any were given) and the problem.
    """
    path = Path(path)
    text, data = read_toml(path, kind)
    given = {k: v for k, v in (overrides or {}).items() if v is not None}
    data = merge(data, given)
    try:
        config = build(data, default_name=path.stem)
    except ValueError as exc:
        where = f"{kind} file {str(path)!r}" + (" with command-line flags" if given else "")
        raise ValueError(f"{where}: {exc}") from None
    return dataclasses.replace(config, source_text=text, source_path=str(path))
