"""Simulated confirm stages on known truths: how :func:`vpopt.stats.select` and
:func:`vpopt.stats.equivalence` behave on scores like ours (``benchmarks/bench_select.py``).

Layout: a simulated table is ``(reps, k, n)``: replicate, candidate (index 0 is the
best), seed. Score = true mean + per-seed effect shared by all candidates (sd
``SEED_SD``) + per-run noise (sd ``NOISE_SD``). Cells (``CELLS``):

- ``gaussian``: normal noise; the best leads the others (all equal) by exactly ``delta``
  (the slippage configuration, least favourable for KN);
- ``longtail``: noise ``-(L - E L)`` for ``L`` lognormal(0, 0.75), rescaled to sd
  ``NOISE_SD``: failed runs make a long lower tail; same means as ``gaussian``;
- ``bimodal``: a run is stuck near ``STUCK_AT`` (sd ``STUCK_SD``) with probability 0.05
  (best) or 0.25 (others), else normal around a non-stuck mean chosen so that the TRUE
  means are those of ``gaussian`` (lead exactly ``delta``; the others learn better
  when they do learn);
- ``equal``: every candidate has the same mean (any choice is within ``delta``);
- ``spread``: normal, means ``LEVEL - 0.4 delta i``: no indifference-zone gap, so it
  measures the "within delta of the best" half of the guarantee.

Everything draws from the explicit ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import math

import numpy as np

from vpopt.stats.bootstrap_t import _t_star, _welch_t
from vpopt.stats.equivalence import tost_bootstrap, tost_t
from vpopt.stats.selection import (
    DEFAULT_N0,
    RUNNING,
    bonferroni_t,
    first_stage_variances,
    fixed_n,
    fixed_outcome,
    kn_constants,
    race,
)

CELLS = ("gaussian", "longtail", "bimodal", "equal", "spread")
NOISE_SD, SEED_SD, LEVEL = 1.9, 0.8, -7.0
STUCK_AT, STUCK_SD, STUCK_P = -15.0, 0.3, (0.05, 0.25)
LOGNORMAL_SIGMA = 0.75


def true_means(cell: str, k: int, delta: float) -> np.ndarray:
    if cell == "equal":
        return np.full(k, LEVEL)
    if cell == "spread":
        return LEVEL - 0.4 * delta * np.arange(k)
    return np.where(np.arange(k) == 0, LEVEL, LEVEL - delta)


def _stuck_p(k: int) -> np.ndarray:
    return np.where(np.arange(k) == 0, STUCK_P[0], STUCK_P[1])


def run_variances(cell: str, k: int, delta: float) -> np.ndarray:
    """True per-run variance of each candidate (the seed effect excluded)."""
    if cell != "bimodal":
        return np.full(k, NOISE_SD**2)
    p, mu = _stuck_p(k), true_means(cell, k, delta)
    free = (mu - p * STUCK_AT) / (1 - p)
    return (1 - p) * NOISE_SD**2 + p * STUCK_SD**2 + p * (1 - p) * (free - STUCK_AT) ** 2


def noise(cell: str, shape, gen: np.random.Generator) -> np.ndarray:
    """Per-run noise of sd ``NOISE_SD``: normal, or the reflected lognormal."""
    if cell != "longtail":
        return NOISE_SD * gen.standard_normal(shape)
    s2 = LOGNORMAL_SIGMA**2
    mean, sd = math.exp(s2 / 2), math.sqrt((math.exp(s2) - 1) * math.exp(s2))
    return -(gen.lognormal(0.0, LOGNORMAL_SIGMA, shape) - mean) / sd * NOISE_SD


def draw(cell: str, k: int, reps: int, n: int, delta: float,
         gen: np.random.Generator) -> np.ndarray:
    """``(reps, k, n)`` simulated scores of one cell."""
    mu = true_means(cell, k, delta)
    seed = SEED_SD * gen.standard_normal((reps, 1, n))
    if cell != "bimodal":
        return mu[None, :, None] + seed + noise(cell, (reps, k, n), gen)
    p = _stuck_p(k)
    free = (mu - p * STUCK_AT) / (1 - p)
    stuck = gen.random((reps, k, n)) < p[None, :, None]
    runs = np.where(stuck, STUCK_AT + STUCK_SD * gen.standard_normal((reps, k, n)),
                    free[None, :, None] + noise(cell, (reps, k, n), gen))
    return runs + seed


def good(cell: str, chosen: np.ndarray, k: int, delta: float) -> np.ndarray:
    """Correct (IZ cells) or good (within ``delta`` of the best) selections."""
    mu = true_means(cell, k, delta)
    ok = chosen >= 0
    if cell in ("gaussian", "longtail", "bimodal"):
        return ok & (chosen == 0)
    return ok & (mu[np.maximum(chosen, 0)] >= mu.max() - delta - 1e-12)


def _block(cell, k, reps, delta, alpha, n0, variance, gen, compare_kn):
    """One block of replicates: the sequential race and the fixed design on the same data."""
    h2 = kn_constants(k, n0, alpha)[1]
    first = draw(cell, k, reps, n0, delta, gen)
    s2 = first_stage_variances(first, n0)
    n_fix = fixed_n(s2, k, n0, alpha, delta)
    guess = n0 + math.ceil(1.5 * h2 * 2 * run_variances(cell, k, delta).max() / delta**2)
    kn_end = math.ceil(h2 * s2.max() / delta**2) if compare_kn else 0  # KN ends by then
    n = max(guess, int(n_fix.max()), kn_end)
    x = np.concatenate([first, draw(cell, k, reps, n - n0, delta, gen)], axis=-1)
    plain = race(x, n0, h2, delta, "first-stage").chosen if compare_kn else None
    res = race(x, n0, h2, delta, variance)
    for it in range(6):  # rare replicates still racing at the end: give them more seeds
        todo = np.flatnonzero(res.status == RUNNING)
        if todo.size == 0:
            break
        extra = draw(cell, k, todo.size, x.shape[-1] * 2**it, delta, gen)
        x_more = np.concatenate([x[todo], extra], axis=-1)
        sub = race(x_more, n0, h2, delta, variance)
        res = type(res)(*(np.asarray(f).copy() for f in res))
        for full, part in zip(res, sub, strict=True):
            full[todo] = part
    chosen_f, _ = fixed_outcome(x, n_fix, s2, bonferroni_t(k, n0, alpha), delta)
    used = np.where(res.elim > 0, res.elim, res.stage[:, None])
    return {"ok": good(cell, res.chosen, k, delta), "seeds": used.mean(axis=1),
            "stage": res.stage, "equivalent": res.status == 2,
            "unfinished": res.status == RUNNING,
            "fixed_ok": good(cell, chosen_f, k, delta), "fixed_n": n_fix,
            "kn_ok": good(cell, plain, k, delta) if compare_kn else np.zeros(0, bool)}


def simulate_selection(cell: str, k: int, reps: int, delta: float, gen: np.random.Generator,
                       alpha: float = 0.05, n0: int = DEFAULT_N0,
                       variance: str = "running-max", block: int = 500,
                       compare_kn: bool = False) -> dict:
    """Per-replicate outcomes (arrays, concatenated over blocks) of one cell.

    ``ok``: correct (or good) selection; ``seeds``: seeds per candidate; ``stage``: seeds
    of the last survivors; ``fixed_*``: the fixed design on the same data; ``kn_ok``
    (``compare_kn``): KN with first-stage variances, as published.
    """
    parts = [_block(cell, k, min(block, reps - s), delta, alpha, n0, variance, gen,
                    compare_kn)
             for s in range(0, reps, block)]
    return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}


def simulate_tost(cell: str, n: int, margins, reps: int, gen: np.random.Generator,
                  alpha: float = 0.05, paired: bool = True, method: str = "bootstrap-t",
                  n_resamples: int = 999) -> dict:
    """Rejection rates ``{(margin, truth): rate}`` of the TOST, truth in {-m, +m, 0}.

    ``cell`` is ``gaussian`` or ``longtail`` (both viewpoints' runs so distributed) or
    ``skewed`` (a long-tailed, b normal: skewed differences). Paired: per-seed
    differences of two runs (the seed effect cancels); unpaired: two samples each with
    its own seed effects. The bootstrap t* are shift-invariant, so one set of resamples
    per data set serves every margin and truth.
    """
    kinds = {"gaussian": ("gaussian",) * 2, "longtail": ("longtail",) * 2,
             "skewed": ("longtail", "gaussian")}[cell]
    runs = [noise(kind, (reps, n), gen) for kind in kinds]
    if paired:
        a, b = runs[0] - runs[1], None
    else:
        a, b = (r + SEED_SD * gen.standard_normal((reps, n)) for r in runs)
    est, se = _welch_t(a, b)
    if method == "bootstrap-t":
        t_sorted = _t_star(a, b, n_resamples, gen)
    elif paired:
        df = n - 1
    else:
        va, vb = a.var(axis=-1, ddof=1) / n, b.var(axis=-1, ddof=1) / n
        df = (va + vb) ** 2 / ((va**2 + vb**2) / (n - 1))
    out = {}
    for m in margins:
        for truth in (-m, m, 0.0):
            if method == "bootstrap-t":
                _, _, p_lo, p_hi = tost_bootstrap(est + truth, se, t_sorted, m, alpha)
            else:
                _, _, p_lo, p_hi = tost_t(est + truth, se, df, m, alpha)
            out[(m, truth)] = float(np.mean(np.maximum(p_lo, p_hi) < alpha))
    return out
