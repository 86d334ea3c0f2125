"""The names ``vpopt.stats`` accepts, and its defaults: the one list every layer reads.

The search layer's ``[confirm] test``, the report's ``[stats]`` table (``StatsSpec``) and
the ``vpopt report --test/--correction`` flags all validate against these tuples, so a
method added here is selectable everywhere and a name outside them is refused everywhere.
The defaults are the ones chosen by calibration (``docs/statistics.md``, issue 11).
"""

from __future__ import annotations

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
