"""Power of the test ``compare`` actually ran, by simulation on Gaussian scores.

The pooled-t formula in ``vpopt.stats.power`` is the planning model; it overstates the
power of Welch's test at n = 4 (0.22 / 0.66 reported against 0.19 / 0.60 measured at
d = 1 / 2) and says nothing about the bootstrap-t tests. So ``compare`` reports the
power of its own test, simulated once per design and cached:

- Model: Gaussian scores with equal spread in both viewpoints (two-sample tests; the
  effect is ``difference / pooled sd``), or Gaussian per-seed differences (paired tests;
  the effect is ``mean difference / sd of the differences``).
- Every test here is shift-invariant: adding a true difference ``delta`` to viewpoint a
  moves the estimate by ``delta`` and leaves the standard error, the Welch df and the
  bootstrap-t distribution (built from centred runs) unchanged. So each simulated data
  set is drawn and bootstrapped once under the null, keeping its accepted range of the
  t statistic, and the power at any ``delta`` is the fraction of data sets whose shifted
  statistic ``(estimate + delta) / se`` leaves that range: the whole power curve from
  one simulation, and the same curve for power and for the detectable difference.

The simulation uses its own ``numpy.random.Generator`` seeded by the design, so the
reported power does not depend on the caller's ``rng`` and is identical on every call.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
from scipy import optimize, stats

from vpopt.stats.bootstrap_t import bootstrap_t

SIMULATED_TESTS = ("bootstrap-t", "welch", "paired", "paired-t")
#: Simulated data sets per design (Monte Carlo SE of a power near 0.5: 0.006) and
#: bootstrap resamples per data set (the test itself uses 9,999; measured power of the
#: two agrees within 0.02, docs/statistics.md).
POWER_SIMS = 6000
POWER_RESAMPLES = 999
_SEED = 20_260_311
_CODES = {name: i for i, name in enumerate(SIMULATED_TESTS)}


class Curve(NamedTuple):
    """Per simulated null data set: estimate, standard error, accepted t range."""

    estimate: np.ndarray
    se: np.ndarray
    low: np.ndarray
    high: np.ndarray


@functools.lru_cache(maxsize=64)
def null_curve(test: str, n_a: int, n_b: int, alpha: float,
               sims: int = POWER_SIMS, n_resamples: int = POWER_RESAMPLES) -> Curve:
    """Accepted t ranges of ``test`` over ``sims`` Gaussian null data sets (cached)."""
    gen = np.random.default_rng([_SEED, _CODES[test], n_a, n_b, sims, n_resamples])
    paired = test in ("paired", "paired-t")
    a = gen.standard_normal((sims, n_a))
    b = None if paired else gen.standard_normal((sims, n_b))
    if test in ("bootstrap-t", "paired"):
        r = bootstrap_t(a, b, 1 - alpha, gen, n_resamples, rule="hull")
        # the accepted t range, recovered from the interval: low = est - se * hi
        return Curve(r.estimate, r.se, (r.estimate - r.high) / r.se,
                     (r.estimate - r.low) / r.se)
    if paired:
        est, se, df = a.mean(-1), a.std(-1, ddof=1) / np.sqrt(n_a), np.full(sims, n_a - 1.0)
    else:
        va, vb = a.var(-1, ddof=1) / n_a, b.var(-1, ddof=1) / n_b
        est, se = a.mean(-1) - b.mean(-1), np.sqrt(va + vb)
        df = (va + vb) ** 2 / (va**2 / (n_a - 1) + vb**2 / (n_b - 1))
    crit = stats.t.isf(alpha / 2, df)
    return Curve(est, se, -crit, crit)


def simulated_power(test: str, effect: float, n_a: int, n_b: int, alpha: float) -> float:
    """Power of ``test`` at standardised ``effect`` (see the module docstring)."""
    c = null_curve(test, n_a, n_b, alpha)
    t = (c.estimate + abs(effect)) / c.se  # unit spread: effect = shift
    return float(np.mean((t < c.low) | (t > c.high)))


def simulated_mdd(test: str, n_a: int, n_b: int, sd: float, alpha: float,
                  power_target: float) -> float:
    """Smallest true difference (in the units of ``sd``) detected with ``power_target``."""

    def gap(d: float) -> float:
        return simulated_power(test, d, n_a, n_b, alpha) - power_target

    hi = 1.0
    while gap(hi) < 0:
        hi *= 2
        if hi > 1e6:
            return float("inf")
    # the simulated power is a step function of d: bisect to the first step past target
    return float(optimize.bisect(lambda d: gap(d) + 1e-12, 0.0, hi, xtol=1e-6) * sd)


def note_for(test: str) -> str:
    design = ("Gaussian per-seed differences" if test in ("paired", "paired-t")
              else "Gaussian scores of equal spread")
    return f"power simulated for the {test} test on {design} ({POWER_SIMS} data sets)"
