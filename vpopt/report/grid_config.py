"""The grid file: one TOML file (``studies/table3*.toml``) that says what ``vpopt grid`` runs.

Layout (every key optional; the defaults are the paper's Table I/III design)::

    name = "table3"                        # default: the file's stem; reports/<name>/
    objective = "vpopt.objective:evaluate" # any module:function with the same signature
    seeds = 4                              # runs per viewpoint (the paper: 4)
    root_seed = 0                          # the seed list, shared with studies (paired)
    n_jobs = 2                             # processes over all (viewpoint, seed) runs
    runs_dir = "runs"                      # the objective's run cache
    reports_dir = "reports"
    [grid]   thetas = [0, 45, 90]  phis = [30, 45]  radius = 1.8   (GridSpec)
    [budget] preset = "paper"  generations = 200                   (Budget overrides)
    [scene]  visual_detail = "simplified"                          (SceneConfig fields)
    [stats]  test = "bootstrap-t"  correction = "holm"  alpha = 0.05  (StatsSpec)

Unknown keys, wrong types and out-of-range values (a tilt outside (0, 90], an empty grid,
a repeated pan) raise ``ValueError`` naming the key, the value and what is allowed,
before anything runs. This module imports neither torch nor Optuna, so a bad file fails
at once.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vpopt.config import doc, read_toml, replace_checked
from vpopt.objective.budget import Budget, budget_from_table, get_budget
from vpopt.scene.config import SceneConfig
from vpopt.scene.viewpoint import DEFAULT_RADIUS, PAPER_GRID, Viewpoint
from vpopt.stats.choices import StatsSpec

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_OBJECTIVE = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(message)


def _angles(key: str, values: Any) -> tuple[float, ...]:
    """``values`` as a tuple of finite numbers, else ``ValueError`` naming ``grid.<key>``."""
    _require(isinstance(values, list | tuple),
             f"grid.{key} must be a list of angles in degrees, got {values!r}")
    _require(len(values) > 0, f"grid.{key} is empty: the grid needs at least one angle")
    for v in values:
        _require(isinstance(v, int | float) and not isinstance(v, bool)
                 and math.isfinite(v), f"grid.{key} must hold finite numbers, got {v!r}")
    return tuple(float(v) for v in values)


@dataclass(frozen=True)
class GridSpec:
    """The viewpoints: every pan in ``thetas`` at every tilt in ``phis`` (``[grid]``)."""

    thetas: tuple[float, ...] = doc("pan angles in degrees (any finite; reduced to [0, 360))",
                                    default=(0.0, 45.0, 90.0))
    phis: tuple[float, ...] = doc("tilt angles in degrees, each in (0, 90]",
                                  default=(30.0, 45.0))
    radius: float = doc("camera distance in metres (the paper's: 1.8)", default=DEFAULT_RADIUS)

    def __post_init__(self) -> None:
        thetas, phis = _angles("thetas", self.thetas), _angles("phis", self.phis)
        for p in phis:
            _require(0.0 < p <= 90.0, f"grid.phis: tilt {p:g} is outside (0, 90] degrees; "
                     "allowed: 0 < phi <= 90 (90 looks straight down)")
        pans = [Viewpoint(t, 45.0).theta for t in thetas]
        _require(len(set(pans)) == len(pans),
                 f"grid.thetas repeats a pan (modulo 360): {list(thetas)}")
        _require(len(set(phis)) == len(phis), f"grid.phis repeats a tilt: {list(phis)}")
        _require(isinstance(self.radius, int | float) and not isinstance(self.radius, bool)
                 and math.isfinite(self.radius) and self.radius > 0,
                 f"grid.radius must be a number > 0 metres, got {self.radius!r}")
        object.__setattr__(self, "thetas", thetas)
        object.__setattr__(self, "phis", phis)
        object.__setattr__(self, "radius", float(self.radius))

    def viewpoints(self) -> list[Viewpoint]:
        """The grid in the paper's order (Table I: by tilt, then pan)."""
        return [Viewpoint(t, p, self.radius) for p in self.phis for t in self.thetas]

    def to_dict(self) -> dict[str, Any]:
        return {"thetas": list(self.thetas), "phis": list(self.phis), "radius": self.radius}


@dataclass(frozen=True)
class GridConfig:
    """A whole grid. Build it with :func:`load_grid` (or :func:`from_dict`)."""

    name: str = doc("grid name: reports/<name>/", default="table3")
    objective: str = doc("module:function with the signature of vpopt.objective:evaluate",
                         default="vpopt.objective:evaluate")
    seeds: int = doc("runs (seeds) per viewpoint", default=4)
    root_seed: int = doc("seeds the run-seed list (the same list as a study's)", default=0)
    n_jobs: int = doc("processes over all (viewpoint, seed) runs (-1: all cores)", default=2)
    runs_dir: str = doc("folder the objective caches its runs in", default="runs")
    reports_dir: str = doc("folder of reports/<name>/", default="reports")
    grid: GridSpec = field(default_factory=GridSpec)
    budget: Budget = field(default_factory=lambda: get_budget("paper"))
    scene: SceneConfig = field(default_factory=SceneConfig)
    stats: StatsSpec = field(default_factory=StatsSpec)
    source_text: str = doc("the grid file's text (provenance)", default="")
    source_path: str = doc("the grid file's path (provenance)", default="")

    def __post_init__(self) -> None:
        _require(bool(_NAME.match(self.name)),
                 f"name must be letters, digits, '_', '.', '-' (a folder name), got {self.name!r}")
        _require(bool(_OBJECTIVE.match(self.objective)),
                 f"objective must be 'package.module:function', got {self.objective!r}")
        _require(1 <= self.seeds <= 1000, f"seeds must be in [1, 1000], got {self.seeds!r}")
        _require(self.root_seed >= 0, f"root_seed must be >= 0, got {self.root_seed!r}")
        _require(self.n_jobs >= 1 or self.n_jobs == -1,
                 f"n_jobs must be >= 1 or -1 (all cores), got {self.n_jobs!r}")

    @property
    def report_dir(self) -> Path:
        return Path(self.reports_dir) / self.name

    def seed_list(self) -> list[int]:
        """The run seeds: the first ``seeds`` of a study's list for the same ``root_seed``.

        Derived by the search layer's own ``StudyConfig.seed_list`` (prefix-stable), so
        grid and study runs with one root seed share seeds and can be paired.
        """
        from vpopt.search.config import ConfirmConfig, StudyConfig

        study = StudyConfig(root_seed=self.root_seed, seeds_per_trial=self.seeds,
                            confirm=ConfirmConfig(seeds=max(2, self.seeds)))
        return study.seed_list()[:self.seeds]

    def jobs(self) -> list[tuple[Viewpoint, int]]:
        """Every ``(viewpoint, seed)`` run of the grid, viewpoint-major."""
        seeds = self.seed_list()
        return [(vp, s) for vp in self.grid.viewpoints() for s in seeds]

    def identity(self) -> dict[str, Any]:
        """What makes two grid tables comparable (objective, grid, budget, scene, seeds)."""
        return {"objective": self.objective, "grid": self.grid.to_dict(),
                "budget": self.budget.to_dict(), "scene": self.scene.to_dict(),
                "seeds": self.seed_list()}

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
             if f.name != "source_text"}
        for key in ("grid", "budget", "scene"):
            d[key] = getattr(self, key).to_dict()
        d["stats"] = dataclasses.asdict(self.stats)
        return d


def paper_label(theta: float, phi: float) -> str:
    """The Table I letter (a..f) of a viewpoint, or ``""`` if it is not one of the six."""
    for label, t, p in PAPER_GRID:
        if abs(Viewpoint(theta, phi).theta - t) < 1e-6 and abs(phi - p) < 1e-6:
            return label
    return ""


_TABLES = ("grid", "budget", "scene", "stats")


def _section(cls: type, name: str, values: dict[str, Any]) -> Any:
    if cls is SceneConfig and "radius" in values:
        raise ValueError("[scene] has no key 'radius': the radius is part of the viewpoint, "
                         "put it in [grid] (radius = 1.8)")
    try:
        return replace_checked(cls(), values)
    except ValueError as exc:
        raise ValueError(f"[{name}] {exc}") from None


def from_dict(data: dict[str, Any], *, default_name: str = "table3") -> GridConfig:
    """A validated :class:`GridConfig` from a parsed grid file (``dict`` as from TOML)."""
    data = dict(data)
    tables: dict[str, dict[str, Any]] = {}
    for key in _TABLES:
        value = data.pop(key, {})
        if key == "budget" and isinstance(value, str):
            value = {"preset": value}
        _require(isinstance(value, dict), f"[{key}] must be a table, got {value!r}")
        tables[key] = dict(value)
    for key in ("source_text", "source_path"):
        _require(key not in data, f"unknown GridConfig key {key!r} (set by the loader)")
    data.setdefault("name", default_name)
    nested = {"grid": _section(GridSpec, "grid", tables["grid"]),
              "budget": budget_from_table(tables["budget"], "paper"),
              "scene": _section(SceneConfig, "scene", tables["scene"]),
              "stats": _section(StatsSpec, "stats", tables["stats"])}
    base = replace_checked(GridConfig(), data)
    return dataclasses.replace(base, **nested)


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """Merge command-line flags into a parsed grid file (``None`` means not given).

    Keys: ``seeds``, ``n_jobs``, ``runs_dir``, ``reports_dir``, ``name`` (top-level keys)
    and ``budget`` (a preset name: replaces the whole ``[budget]`` table).
    """
    data = dict(data)
    for key, value in overrides.items():
        if value is None:
            continue
        data[key] = {"preset": value} if key == "budget" else value
    return data


def load_grid(path: str | Path, overrides: dict[str, Any] | None = None) -> GridConfig:
    """Read, merge flags into, and validate a grid file; ``ValueError`` names the problem."""
    path = Path(path)
    text, data = read_toml(path, "grid")
    data = apply_overrides(data, overrides or {})
    try:
        config = from_dict(data, default_name=path.stem)
    except ValueError as exc:
        raise ValueError(f"grid file {str(path)!r}: {exc}") from None
    return dataclasses.replace(config, source_text=text, source_path=str(path))
