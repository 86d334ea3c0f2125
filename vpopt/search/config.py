"""The search's tables of the study file: ``[sampler]`` and ``[storage]``.

The study file itself (:class:`vpopt.study.config.StudyConfig`, ``load_study``) is the
study package's: it holds these tables beside the deciding stage's ``[confirm]``
(:mod:`vpopt.decision.config`) and the rest. This module imports neither Optuna nor
scikit-learn, so a study file is checked before either loads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vpopt._moved import forward
from vpopt.config import doc
from vpopt.experiment.files import require

SAMPLER_NAMES = ("sphere-gp", "sphere-botorch", "tpe", "gp", "qmc", "random", "grid")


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


def sampler_seed_of(root_seed: int) -> int:
    """The sampler's (and the study's models') seed, derived from the study's root seed."""
    return int(np.random.SeedSequence([int(root_seed), 1]).generate_state(1)[0])


_STUDY = "vpopt.study.config"
_DECISION = "vpopt.decision.config"
__getattr__ = forward(__name__, {
    **dict.fromkeys(("StudyConfig", "FidelityConfig", "AFTER_THE_DECISION", "from_dict",
                     "apply_overrides", "load_study"), _STUDY),
    **dict.fromkeys(("ConfirmConfig", "CONFIRM_RULES", "BASELINES"), _DECISION)})
