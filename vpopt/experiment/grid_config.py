"""The grid file: one TOML file (``studies/table3*.toml``) that says what ``vpopt grid`` runs.

Layout (every key optional; the defaults are the paper's Table I/III design)::

    name = "table3"                        # default: the file's stem; reports/<name>/
    objective = "vpopt.objective:evaluate" # module:attribute naming an Objective
    seeds = 4                              # runs per viewpoint (the paper: 4)
    root_seed = 0                          # the seed list, shared with studies (paired)
    n_jobs = 2                             # processes over all (viewpoint, seed) runs
    runs_dir = "runs"                      # the objective's run cache
    reports_dir = "reports"
    [grid]   thetas = [0, 45, 90]  phis = [30, 45]  radius = 1.8   (GridSpec)
    [budget] preset = "paper"  generations = 200                   (Budget overrides)
    [scene]  visual_detail = "simplified"                          (SceneConfig fields)
    [stats]  test = "bootstrap-t"  correction = "holm"  alpha = 0.05  (StatsSpec)
    [compute] backend = "dask"  scheduler = "tcp://host:8786"      (ComputeConfig)

Unknown keys, wrong types and out-of-range values (a tilt outside (0, 90], an empty grid,
a repeated pan) raise ``ValueError`` naming the key, the value and what is allowed,
before anything runs. This module imports neither torch nor Optuna, so a bad file fails
at once.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vpopt.config import doc
from vpopt.experiment.files import (
    ExperimentConfig,
    build_config,
    build_section,
    compute_section,
    load_config,
    require,
    scene_section,
    seed_list,
)
from vpopt.experiment.files import apply_overrides as merge_flags
from vpopt.objective.budget import Budget, budget_from_table, get_budget
from vpopt.scene.viewpoint import DEFAULT_RADIUS, Viewpoint
from vpopt.stats.choices import StatsSpec


def _angles(key: str, values: Any) -> tuple[float, ...]:
    """``values`` as a tuple of finite numbers, else ``ValueError`` naming ``grid.<key>``."""
    require(isinstance(values, list | tuple),
             f"grid.{key} must be a list of angles in degrees, got {values!r}")
    require(len(values) > 0, f"grid.{key} is empty: the grid needs at least one angle")
    for v in values:
        require(isinstance(v, int | float) and not isinstance(v, bool)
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
            require(0.0 < p <= 90.0, f"grid.phis: tilt {p:g} is outside (0, 90] degrees; "
                     "allowed: 0 < phi <= 90 (90 looks straight down)")
        pans = [Viewpoint(t, 45.0).theta for t in thetas]
        require(len(set(pans)) == len(pans),
                 f"grid.thetas repeats a pan (modulo 360): {list(thetas)}")
        require(len(set(phis)) == len(phis), f"grid.phis repeats a tilt: {list(phis)}")
        require(isinstance(self.radius, int | float) and not isinstance(self.radius, bool)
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
class GridConfig(ExperimentConfig):
    """A whole grid. Build it with :func:`load_grid` (or :func:`from_dict`)."""

    name: str = doc("grid name: reports/<name>/", default="table3")
    n_jobs: int = doc("processes over all (viewpoint, seed) runs (-1: all cores)", default=2)
    budget: Budget = field(default_factory=lambda: get_budget("paper"))
    seeds: int = doc("runs (seeds) per viewpoint", default=4)
    grid: GridSpec = field(default_factory=GridSpec)
    stats: StatsSpec = field(default_factory=StatsSpec)

    def __post_init__(self) -> None:
        super().__post_init__()
        require(1 <= self.seeds <= 1000, f"seeds must be in [1, 1000], got {self.seeds!r}")

    def seed_list(self) -> list[int]:
        """The run seeds: :func:`vpopt.experiment.files.seed_list`, as a study's, so grid
        and study runs with one root seed share seeds and can be paired."""
        return seed_list(self.root_seed, self.seeds)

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
        d["compute"] = self.compute.to_dict()
        return d


_RADIUS = "[grid] (radius = 1.8)"
_SECTIONS = {
    "grid": lambda values: build_section(GridSpec, "grid", values, _RADIUS),
    "budget": lambda values: budget_from_table(values, "paper"),
    "scene": lambda values: scene_section(values, _RADIUS),
    "stats": lambda values: build_section(StatsSpec, "stats", values, _RADIUS),
    "compute": compute_section,
}


def from_dict(data: dict[str, Any], *, default_name: str = "table3") -> GridConfig:
    """A validated :class:`GridConfig` from a parsed grid file (``dict`` as from TOML)."""
    return build_config(GridConfig, data, kind="grid", default_name=default_name,
                        sections=_SECTIONS, shorthand={"budget": "preset", "scene": "file"})


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """Merge command-line flags into a parsed grid file (``None`` means not given).

    Keys: ``seeds``, ``n_jobs``, ``runs_dir``, ``reports_dir``, ``name`` (top-level keys),
    ``budget`` (a preset name: replaces the whole ``[budget]`` table) and ``scheduler``
    (``[compute] backend = "dask"`` at that address).
    """
    return merge_flags(data, overrides)


def load_grid(path: str | Path, overrides: dict[str, Any] | None = None) -> GridConfig:
    """Read, merge flags into, and validate a grid file; ``ValueError`` names the problem."""
    return load_config(path, "grid", overrides, apply_overrides, from_dict)
