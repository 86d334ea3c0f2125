"""The names ``vpopt.stats`` accepts, and its defaults: the one list every layer reads.

The search layer's ``[confirm] test``, the ``[stats]`` table of grid files and reports
(:class:`StatsSpec`, defined here) and the ``vpopt report --test/--correction`` flags all
validate against these tuples, so a method added here is selectable everywhere and a name
outside them is refused everywhere.
The defaults are the ones chosen by calibration (``docs/statistics.md``, issue 11).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vpopt.config import doc

#: Intervals of one viewpoint's mean score (``mean_interval``, ``summarize``).
MEAN_METHODS = ("bootstrap-t", "t", "bca", "percentile")
#: Intervals of a difference of means (``difference_interval``).
DIFFERENCE_METHODS = ("bootstrap-t", "welch", "bca", "percentile", "paired", "paired-t")
#: Two-viewpoint tests (``compare``, ``pairwise``).
TESTS = ("bootstrap-t", "welch", "mannwhitney", "permutation", "paired", "paired-t")
#: The tests that match runs by seed.
PAIRED_TESTS = ("paired", "paired-t")
#: Multiple-comparison corrections (``adjust``, ``pairwise``).
CORRECTIONS = ("holm", "bonferroni", "fdr_bh", "none")

DEFAULT_INTERVAL = "bootstrap-t"
#: For independent samples; ``DEFAULT_PAIRED_TEST`` when every viewpoint has the same seeds.
DEFAULT_TEST = "bootstrap-t"
DEFAULT_PAIRED_TEST = "paired"
DEFAULT_CORRECTION = "holm"


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(message)


@dataclass(frozen=True)
class StatsSpec:
    """How a report compares viewpoints (a grid file's ``[stats]`` table).

    The report's intervals are ``vpopt.stats``' default (bootstrap-t), drawn from a
    Generator seeded with ``seed`` (:meth:`rng`), so a rebuilt report shows the same
    numbers.
    """

    test: str = doc(f"two-viewpoint test: {', '.join(TESTS)}", default=DEFAULT_TEST)
    correction: str = doc(f"multiple-comparison correction: {', '.join(CORRECTIONS)}",
                          default=DEFAULT_CORRECTION)
    alpha: float = doc("significance level of the corrected tests", default=0.05)
    confidence: float = doc("confidence level of the intervals", default=0.95)
    power: float = doc("target power of the seeds-needed note", default=0.8)
    seed: int = doc("seeds the report's resampling (bootstrap intervals and tests)",
                    default=0)
    delta: float | None = doc(
        "equivalence margin in score units for claims of smallness (TOST); unset: "
        "delta_normalised of the image-blind to oracle range", default=None)
    delta_normalised: float = doc(
        "the equivalence margin as a fraction of the image-blind to oracle range",
        default=0.1)
    first_stage: int = doc(
        "seeds every viewpoint gets before the select rule on a grid's claims may "
        "eliminate one (vpopt.report.claim_races; at most the grid's seeds)", default=5)

    def __post_init__(self) -> None:
        _require(isinstance(self.seed, int) and not isinstance(self.seed, bool)
                 and self.seed >= 0, f"stats.seed must be an integer >= 0, got {self.seed!r}")
        _require(self.test in TESTS, f"stats.test must be one of {', '.join(TESTS)}, "
                 f"got {self.test!r}")
        _require(self.correction in CORRECTIONS, "stats.correction must be one of "
                 f"{', '.join(CORRECTIONS)}, got {self.correction!r}")
        _require(self.delta is None or (isinstance(self.delta, float) and
                                        0 < self.delta < float("inf")),
                 f"stats.delta must be a finite number > 0, got {self.delta!r}")
        _require(isinstance(self.delta_normalised, float) and 0 < self.delta_normalised <= 1,
                 f"stats.delta_normalised must be in (0, 1], got {self.delta_normalised!r}")
        _require(isinstance(self.first_stage, int) and not isinstance(self.first_stage, bool)
                 and self.first_stage >= 2,
                 f"stats.first_stage must be an integer >= 2 seeds, got {self.first_stage!r}")
        for key in ("alpha", "confidence", "power"):
            value = getattr(self, key)
            _require(0 < value < 1, f"stats.{key} must be in (0, 1), got {value!r}")

    def rng(self) -> np.random.Generator:
        """A fresh ``numpy.random.Generator`` seeded with ``seed`` (one per stats call)."""
        return np.random.default_rng(self.seed)
