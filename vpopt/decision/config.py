"""The deciding stage's table of the study file, ``[confirm]``, and what it reads of the rest.

:class:`ConfirmConfig` is the ``[confirm]`` table: how many candidates, the baseline, the
rule (``select``: the race, :mod:`vpopt.decision.race`; ``fixed``: a fixed number of
seeds), the test and its levels. :class:`StudySettings` names every other field of the
study file that this package reads; :class:`vpopt.study.config.StudyConfig` has them
all. It is a protocol, so the deciding package never imports the study package that runs
it. This module imports neither Optuna nor scikit-learn.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from vpopt.config import doc
from vpopt.experiment.files import require
from vpopt.objective.base import RunSpec
from vpopt.scene.viewpoint import PAPER_GRID
from vpopt.search.config import SamplerConfig
from vpopt.search.space import SearchSpace
from vpopt.stats import selection as stats_selection
from vpopt.stats.choices import DEFAULT_PAIRED_TEST, TESTS

CONFIRM_RULES = ("select", "fixed")
BASELINES = ("best-grid", "none") + tuple(label for label, _, _ in PAPER_GRID)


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


class StudySettings(Protocol):
    """The fields of a study file the deciding stage reads, and never writes
    (``StudyConfig`` has them all)."""

    name: str
    objective: str
    n_jobs: int
    root_seed: int
    seeds_per_trial: int
    search: SearchSpace
    sampler: SamplerConfig
    confirm: ConfirmConfig
    #: the ``[fidelities]`` table: its ``map_checks`` (:mod:`vpopt.decision.map_checks`)
    fidelities: Any

    def run_spec(self) -> RunSpec: ...

    def sampler_seed(self) -> int: ...
