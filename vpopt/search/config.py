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

import numpy as np

from vpopt.config import doc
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
from vpopt.search.fidelity_checks import (
    FIDELITY_USES,
    MAX_SCREEN_POINTS,
    check_study_fidelities,
)
from vpopt.search.space import SearchSpace
from vpopt.stats import selection as stats_selection
from vpopt.stats.choices import DEFAULT_PAIRED_TEST, TESTS

CONFIRM_RULES = ("select", "fixed")
SAMPLER_NAMES = ("sphere-gp", "sphere-botorch", "tpe", "gp", "qmc", "random", "grid")
BASELINES = ("best-grid", "none") + tuple(label for label, _, _ in PAPER_GRID)

@dataclass(frozen=True)
class SamplerConfig:
    """How trials are proposed (the ``[sampler]`` table, or ``sampler = "name"``)."""

    name: str = doc(f"search strategy: {', '.join(SAMPLER_NAMES)}", default="sphere-gp")
    n_startup_trials: int = doc(
        "complete trials (warm-start points included) before the model takes over "
        "(sphere-gp, tpe, gp)", default=10)
    n_candidates: int = doc("sphere-gp: Sobol candidate points per proposal", default=1024)
    acquisition: str = doc(
        "sphere-gp: ucb (posterior mean + ucb_beta * latent sd) or ei (expected "
        "improvement over the best posterior mean)", default="ucb")
    ucb_beta: float = doc("sphere-gp: exploration weight of ucb (mean + beta * sd)", default=3.0)
    explore_every: int = doc(
        "sphere-gp: every k-th trial is a global step into the least explored cap "
        "(0: never)", default=4)
    explore_lengthscale: float = doc(
        "sphere-gp: length scale (degrees of arc) of the global step's model: the "
        "smallest feature it looks for", default=15.0)

    def __post_init__(self) -> None:
        require(self.name in SAMPLER_NAMES, f"sampler.name: unknown sampler {self.name!r}; "
                                             f"allowed: {', '.join(SAMPLER_NAMES)}")
        require(self.n_startup_trials >= 0,
                 f"sampler.n_startup_trials must be >= 0, got {self.n_startup_trials!r}")
        require(16 <= self.n_candidates <= 65536,
                 f"sampler.n_candidates must be in [16, 65536], got {self.n_candidates!r}")
        require(self.acquisition in ("ucb", "ei"),
                 f"sampler.acquisition must be 'ucb' or 'ei', got {self.acquisition!r}")
        require(self.ucb_beta >= 0, f"sampler.ucb_beta must be >= 0, got {self.ucb_beta!r}")
        require(self.explore_every >= 0,
                 f"sampler.explore_every must be >= 0, got {self.explore_every!r}")
        require(2.0 <= self.explore_lengthscale <= 90.0,
                 "sampler.explore_lengthscale must be in [2, 90] degrees, got "
                 f"{self.explore_lengthscale!r}")


@dataclass(frozen=True)
class StorageConfig:
    """Where the trials live (the ``[storage]`` table, or ``storage = "url"``)."""

    url: str = doc("Optuna RDB URL; empty: sqlite:///<reports_dir>/<name>/study.db", default="")
    heartbeat_interval: int = doc(
        "seconds between a running trial's heartbeats (server databases only)", default=60)
    grace_period: int = doc(
        "seconds without a heartbeat after which a trial is failed and re-queued",
        default=180)

    def __post_init__(self) -> None:
        require(self.url == "" or "://" in self.url,
                 f"storage.url must be an SQLAlchemy URL like sqlite:///path.db or "
                 f"postgresql://user@host/db, got {self.url!r}")
        require(self.heartbeat_interval >= 1,
                 f"storage.heartbeat_interval must be >= 1 second, got {self.heartbeat_interval!r}")
        require(self.grace_period > self.heartbeat_interval,
                 f"storage.grace_period must exceed heartbeat_interval "
                 f"({self.heartbeat_interval}), got {self.grace_period!r}")


@dataclass(frozen=True)
class ConfirmConfig:
    """The final stage: re-evaluate the best candidates with more seeds (``[confirm]``)."""

    n_candidates: int = doc("viewpoints (best by posterior mean) to confirm; 0 skips", default=3)
    seeds: int = doc("seeds per confirmed viewpoint: the first of the study's seed list "
                     "(>= 2; the search's seeds are reused)", default=8)
    min_separation: float = doc("degrees of arc between two confirmed viewpoints", default=10.0)
    baseline: str = doc(
        "what each candidate is tested against: best-grid (the paper viewpoint with the "
        "highest posterior mean), a..f (that paper viewpoint) or none", default="best-grid")
    test: str = doc(
        f"vpopt.stats.compare test of candidate vs baseline: {', '.join(TESTS)} (paired: "
        "the bootstrap-t on per-seed differences, valid because every viewpoint gets the "
        "same seeds)", default=DEFAULT_PAIRED_TEST)
    alpha: float = doc("significance level of the test, and 1 - the select rule's "
                       "confidence", default=0.05)
    confidence: float = doc("confidence level of the reported intervals", default=0.95)
    rule: str = doc(
        "select: a race (Kim & Nelson's fully sequential procedure) that adds seeds to the "
        "viewpoints still undecided and ends with one within delta of the best, a set "
        "equivalent within delta, or max_seeds reached; fixed: every viewpoint on `seeds` "
        "seeds, then tests against the baseline", default="select")
    delta: float | None = doc(
        "select: the indifference zone in reward units (a difference smaller than this "
        "does not matter); unset: delta_normalised of the blind-to-oracle range",
        default=None)
    delta_normalised: float = doc(
        "select: delta as a fraction of the image-blind -> oracle score range (0.1 at "
        "standard: 1.55 reward units, 3.1 cm of mean tip-to-target distance per frame; "
        "docs/statistics.md, 'Selection')", default=0.1)
    first_stage: int = doc("select: seeds every viewpoint gets before any is eliminated",
                           default=stats_selection.DEFAULT_N0)
    max_seeds: int = doc("select: the most seeds any viewpoint gets", default=40)

    def __post_init__(self) -> None:
        require(self.rule in CONFIRM_RULES,
                 f"confirm.rule must be one of {', '.join(CONFIRM_RULES)}, got {self.rule!r}")
        require(self.delta is None or (isinstance(self.delta, float) and 0 < self.delta
                                       < float("inf")),
                 f"confirm.delta must be a finite number > 0 (reward units), got "
                 f"{self.delta!r}")
        require(isinstance(self.delta_normalised, float) and 0 < self.delta_normalised <= 1,
                 f"confirm.delta_normalised must be in (0, 1], got {self.delta_normalised!r}")
        require(self.first_stage >= 2,
                 f"confirm.first_stage must be >= 2 seeds, got {self.first_stage!r}")
        require(self.max_seeds >= self.first_stage,
                 f"confirm.max_seeds must be >= confirm.first_stage ({self.first_stage}), "
                 f"got {self.max_seeds!r}")
        require(0 <= self.n_candidates <= 20,
                 f"confirm.n_candidates must be in [0, 20], got {self.n_candidates!r}")
        require(self.seeds >= 2, f"confirm.seeds must be >= 2, got {self.seeds!r}")
        require(0 <= self.min_separation <= 90,
                 f"confirm.min_separation must be in [0, 90] degrees, got {self.min_separation!r}")
        require(self.baseline in BASELINES,
                 f"confirm.baseline must be one of {', '.join(BASELINES)}, got {self.baseline!r}")
        require(self.test in TESTS,
                 f"confirm.test must be one of {', '.join(TESTS)}, got {self.test!r}")
        require(0 < self.alpha < 1, f"confirm.alpha must be in (0, 1), got {self.alpha!r}")
        require(0 < self.confidence < 1,
                 f"confirm.confidence must be in (0, 1), got {self.confidence!r}")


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
        "root_seed (at least vpopt.search.fidelity_checks.screen_minimum)",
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
        "vpopt.search.map_checks)", default=2)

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


def sampler_seed_of(root_seed: int) -> int:
    """The sampler's (and the study's models') seed, derived from the study's root seed."""
    return int(np.random.SeedSequence([int(root_seed), 1]).generate_state(1)[0])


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
