"""The study file: one TOML file (``studies/*.toml``) that says everything a study needs.

Layout (every key optional except where noted; see ``docs/search.md`` and the field docs
below, which are also the ``--help`` of the dataclasses)::

    name = "demo"                          # default: the file's stem
    objective = "vpopt.objective:evaluate" # module:attribute naming an Objective
    n_trials = 30                          # COMPLETE trials the study ends with
    seeds_per_trial = 2
    n_jobs = 2                             # processes: n_jobs // seeds_per_trial trials at once
    root_seed = 0
    warm_start = true                      # enqueue the paper's six viewpoints first
    [search]   pan = [0, 360]  tilt = [10, 85]  radius = 1.6      (SearchSpace)
    [sampler]  name = "sphere-gp"  n_startup_trials = 10          (SamplerConfig)
    [budget]   preset = "quick"  generations = 200                (Budget field overrides)
    [scene]    visual_detail = "simplified"                       (SceneConfig fields)
    [storage]  url = "postgresql://..."                           (StorageConfig)
    [confirm]  n_candidates = 3  seeds = 8                        (ConfirmConfig)
    [fidelities] screen = "pkg.mod:attr"  screen_points = 512  decision = "objective"
                                                                  (FidelityConfig)
    [compute]  backend = "dask"  scheduler = "tcp://host:8786"    (ComputeConfig)

Unknown keys, wrong types and out-of-range values raise ``ValueError`` naming the key,
the value and what is allowed, before anything opens a database or runs a trial. This
module imports neither Optuna nor scikit-learn, so a bad file fails fast; the tests it
accepts are ``vpopt.stats.TESTS``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vpopt.config import doc
from vpopt.decision.config import ConfirmConfig
from vpopt.experiment.files import (
    OBJECTIVE,
    ExperimentConfig,
    build_config,
    build_section,
    compute_section,
    load_config,
    require,
    scene_section,
    seed_list,
)
from vpopt.experiment.files import (
    apply_overrides as merge_flags,
)
from vpopt.masking import mask_url
from vpopt.objective.budget import budget_from_table
from vpopt.scene.config import SceneConfig
from vpopt.scene.viewpoint import PAPER_GRID
from vpopt.search.config import SamplerConfig, StorageConfig, sampler_seed_of
from vpopt.search.space import SearchSpace
from vpopt.study.fidelity_checks import (
    FIDELITY_USES,
    MAX_SCREEN_POINTS,
    check_study_fidelities,
)

#: ``[fidelities]`` fields that act only after the decision (the map's checks): not part
#: of a study's identity, since they cannot make two studies' trials incomparable
AFTER_THE_DECISION = ("map_checks",)


@dataclass(frozen=True)
class FidelityConfig:
    """A cheap screen rung mapped over the zone before the search (``[fidelities]``).

    Absent (the default, ``screen = ""``): no screen, the study is single-fidelity and
    reads and behaves exactly as before.
    """

    screen: str = doc("module:attribute naming the screen rung, an Objective instance "
                      "evaluated at screen_points viewpoints before the search", default="")
    screen_points: int = doc(
        "viewpoints the screen maps: scrambled Sobol, area-uniform over the zone, from "
        "root_seed (at least vpopt.study.fidelity_checks.screen_minimum)",
        default=512)
    screen_seeds: int = doc("screen runs per viewpoint (the first seeds of root_seed's list)",
                            default=1)
    decision: str = doc(
        "the decision rung: 'objective' (the study's objective at its budget: the search "
        "trials and the confirm stage) or module:attribute naming that same objective",
        default="")
    use: str = doc(f"how the search's model uses the screen: {', '.join(FIDELITY_USES)} "
                   "(the GP's prior mean a + b s(x), a and b fitted on the trials)",
                   default="prior-mean")
    map_checks: int = doc(
        "decision-rung views run after the decision where the screen is lowest, so the "
        "worse-region map's slope b is measured where the search never went (0: none; "
        "vpopt.decision.map_checks)", default=2)

    def __post_init__(self) -> None:
        given = any(getattr(self, f.name) != f.default for f in dataclasses.fields(self))
        require(not given or bool(self.screen),
                 "fidelities.screen: a [fidelities] table must name its screen rung "
                 "(module:attribute of an Objective)")
        if not self.screen:
            return
        require(bool(OBJECTIVE.match(self.screen)),
                 f"fidelities.screen must be 'package.module:attribute', got {self.screen!r}")
        require(bool(self.decision),
                 "fidelities.decision: a [fidelities] table must name its decision rung: "
                 "'objective' (the study's objective at its budget) or module:attribute")
        require(self.decision == "objective" or bool(OBJECTIVE.match(self.decision)),
                 "fidelities.decision must be 'objective' or 'package.module:attribute', "
                 f"got {self.decision!r}")
        require(self.use in FIDELITY_USES, f"fidelities.use must be one of "
                 f"{', '.join(FIDELITY_USES)}, got {self.use!r}")
        require(1 <= self.screen_seeds <= 100,
                 f"fidelities.screen_seeds must be in [1, 100], got {self.screen_seeds!r}")
        require(isinstance(self.map_checks, int) and not isinstance(self.map_checks, bool)
                 and 0 <= self.map_checks <= 20,
                 f"fidelities.map_checks must be an integer in [0, 20], got "
                 f"{self.map_checks!r}")
        require(self.screen_points <= MAX_SCREEN_POINTS,
                 f"fidelities.screen_points must be <= {MAX_SCREEN_POINTS} (the screen's "
                 f"interpolant is a GP on every point), got {self.screen_points!r}")

    @property
    def enabled(self) -> bool:
        return bool(self.screen)


@dataclass(frozen=True)
class StudyConfig(ExperimentConfig):
    """A whole study. Build it with :func:`load_study` (or ``from_dict``), never by hand."""

    n_jobs: int = doc("processes running runs in parallel (-1: all cores): a trial's "
                      "seeds, and floor(n_jobs / seeds_per_trial) trials at once",
                      default=1)
    n_trials: int = doc("COMPLETE trials the study ends with (resuming counts old ones)",
                        default=30)
    seeds_per_trial: int = doc("training runs (seeds) per viewpoint during the search",
                               default=2)
    warm_start: bool = doc("enqueue the paper's six viewpoints as the first trials",
                           default=True)
    max_consecutive_failures: int = doc("stop after this many failed trials in a row",
                                        default=3)
    search: SearchSpace = field(default_factory=SearchSpace)
    sampler: SamplerConfig = field(default_factory=SamplerConfig)
    storage: StorageConfig = field(default_factory=StorageConfig)
    confirm: ConfirmConfig = field(default_factory=ConfirmConfig)
    fidelities: FidelityConfig = field(default_factory=FidelityConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        self._check_fidelities()
        require(self.n_trials >= 1, f"n_trials must be an integer >= 1, got {self.n_trials!r}")
        require(1 <= self.seeds_per_trial <= 1000,
                 f"seeds_per_trial must be in [1, 1000], got {self.seeds_per_trial!r}")
        require(self.max_consecutive_failures >= 1,
                 f"max_consecutive_failures must be >= 1, got {self.max_consecutive_failures!r}")
        n_grid = len(PAPER_GRID)
        require(self.sampler.name != "grid" or self.n_trials <= n_grid,
                 f"n_trials must be <= {n_grid} with sampler 'grid' (the paper's {n_grid} "
                 f"viewpoints), got {self.n_trials!r}")

    def _check_fidelities(self) -> None:
        if self.fidelities.enabled:
            check_study_fidelities(self.fidelities, self.sampler.name,
                                   self.sampler.explore_lengthscale, self.objective,
                                   self.search.zone())

    @property
    def storage_url(self) -> str:
        return self.storage.url or f"sqlite:///{self.report_dir / 'study.db'}"

    def seed_list(self) -> list[int]:
        """The run seeds shared by every viewpoint (paired comparisons), from ``root_seed``
        (:func:`vpopt.experiment.files.seed_list`: prefix-stable, so asking for more
        confirm seeds later extends the list without changing the seeds already used)."""
        cfg = self.confirm
        most = cfg.max_seeds if cfg.rule == "select" and cfg.n_candidates else cfg.seeds
        return seed_list(self.root_seed, max(self.seeds_per_trial, cfg.seeds, most))

    def sampler_seed(self) -> int:
        return sampler_seed_of(self.root_seed)

    def identity(self) -> dict[str, Any]:
        """What makes two trials comparable; a resumed study must match it exactly."""
        out = {"objective": self.objective, "search": self.search.to_dict(),
               "budget": self.budget.to_dict(), "scene": self.scene.to_dict(),
               "seeds_per_trial": self.seeds_per_trial, "root_seed": self.root_seed}
        if self.fidelities.enabled:  # only then: an existing study's identity is unchanged
            out["fidelities"] = {k: v for k, v in dataclasses.asdict(self.fidelities).items()
                                 if k not in AFTER_THE_DECISION}
        return out

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
             if f.name not in ("source_text",)}
        for key in ("search", "budget", "scene"):
            d[key] = getattr(self, key).to_dict()
        for key in ("sampler", "storage", "confirm"):
            d[key] = dataclasses.asdict(getattr(self, key))
        d["storage"]["url"] = mask_url(d["storage"]["url"])  # never a password in a record
        d["compute"] = self.compute.to_dict()
        if self.fidelities.enabled:
            d["fidelities"] = dataclasses.asdict(self.fidelities)
        else:
            d.pop("fidelities")
        return d


#: ``sampler = "tpe"`` is short for ``[sampler] name = "tpe"``, and so on.
_SHORTHAND = {"sampler": "name", "storage": "url", "budget": "preset", "scene": "file"}
_RADIUS = "[search] (radius = 1.6 or radius = [1.2, 2.0])"


def _section(cls: type, name: str) -> Any:
    return lambda values: build_section(cls, name, values, _RADIUS)


_SECTIONS = {
    "search": _section(SearchSpace, "search"),
    "sampler": _section(SamplerConfig, "sampler"),
    "budget": lambda values: budget_from_table(values, "quick"),
    "scene": lambda values: scene_section(values, _RADIUS),
    "storage": _section(StorageConfig, "storage"),
    "confirm": _section(ConfirmConfig, "confirm"),
    "fidelities": _section(FidelityConfig, "fidelities"),
    "compute": compute_section,
}


def from_dict(data: dict[str, Any], *, default_name: str = "study") -> StudyConfig:
    """A validated :class:`StudyConfig` from a parsed study file (``dict`` as from TOML).

    A scene's allowed camera region is the search space's default: a ``[search]`` key the
    file leaves out is the scene's range, and one it gives must lie inside that region.
    A ``[fidelities]`` decision rung named as module:attribute is the study's objective
    when the file gives no ``objective`` key.
    """
    fid = data.get("fidelities")
    decision = fid.get("decision") if isinstance(fid, dict) else None
    if isinstance(decision, str) and decision != "objective" and "objective" not in data:
        data = {**data, "objective": decision}
    config = build_config(StudyConfig, data, kind="study", default_name=default_name,
                          sections=_SECTIONS, shorthand=_SHORTHAND)
    given = data.get("search") if isinstance(data.get("search"), dict) else {}
    return dataclasses.replace(config, search=_within_region(config.search,
                                                             config.scene, given))


def _within_region(space: SearchSpace, scene: SceneConfig, given: dict[str, Any]
                   ) -> SearchSpace:
    region = scene.camera_region
    if region == type(region)():  # the default region: the search space as it was
        return space
    radius = region.radius[0] if not region.radius_searched else list(region.radius)
    defaults = {"pan": list(region.pan), "tilt": list(region.tilt), "radius": radius}
    space = dataclasses.replace(space, **{k: v for k, v in defaults.items()
                                          if k not in given})
    zone = space.zone()
    for key, (lo, hi) in (("tilt", zone.tilt), ("radius", zone.radius)):
        allowed = getattr(region, key)
        require(allowed[0] - 1e-9 <= lo and hi <= allowed[1] + 1e-9,
                 f"search.{key} {[lo, hi]} is outside the scene's allowed camera region "
                 f"{key} {list(allowed)}")
    if region.pan[1] - region.pan[0] < 360.0 - 1e-9:
        require(region.pan[0] - 1e-9 <= zone.pan[0] and zone.pan[1] <= region.pan[1] + 1e-9,
                 f"search.pan {list(zone.pan)} is outside the scene's allowed camera region "
                 f"pan {list(region.pan)}")
    return space


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """Merge command-line overrides into a parsed study file (``None`` means not given).

    Keys: ``n_trials``, ``n_jobs``, ``seeds`` (seeds_per_trial), ``storage`` (url),
    ``scheduler`` (``[compute] backend = "dask"`` at that address),
    ``budget`` (a preset name: replaces the whole ``[budget]`` table), ``confirm``
    (confirm.n_candidates), ``sampler`` (sampler.name), ``name``.
    """
    return merge_flags(data, overrides, renames={"seeds": "seeds_per_trial"},
                       shorthand=_SHORTHAND,
                       table_keys={"storage": ("storage", "url"),
                                   "confirm": ("confirm", "n_candidates"),
                                   "sampler": ("sampler", "name")})


def load_study(path: str | Path, overrides: dict[str, Any] | None = None) -> StudyConfig:
    """Read, merge flags into, and validate a study file; ``ValueError`` names the problem."""
    return load_config(path, "study", overrides, apply_overrides, from_dict)
