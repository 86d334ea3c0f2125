"""How a cheap rung agrees with ``standard``, how high agreement can go, and where noise is.

Layout: ``groups`` maps a view's key to its run scores (one per seed), as for
:func:`vpopt.stats.variance.variance_share`.

**Agreement** (:func:`agreement`): over the views both sides have, the Spearman
correlation ``rho`` of the rung's view means with ``standard``'s view means, its
``scipy.stats.spearmanr`` p, and a percentile bootstrap interval (views resampled with
replacement, ``n_boot`` times; seeded).

**Ceiling** (:func:`ceiling`): ``standard``'s view means are noisy, so even a perfect
score (the views' true means) would not reach ``rho = 1``. With ``standard``'s ICC
``rho_I`` (one-way ANOVA over the same views) and ``n_i`` runs at view ``i``, the
reliability of view ``i``'s mean is ``R_i = n_i rho_I / (1 + (n_i - 1) rho_I)``, and the
Pearson correlation of the true means with the observed ones is::

    r_max = sqrt(rho_I / (rho_I + (1 - rho_I) mean_i(1 / n_i)))

(``sqrt(R)`` for equal ``n``). The Spearman ceiling is simulated: true means
``a_i ~ N(0, rho_I)``, observed ``a_i + N(0, (1 - rho_I) / n_i)``, the median
``spearman(a, observed)`` over ``sims`` draws; also at the ICC interval's upper end.

**Nested variance components** (:func:`nested_components`): a balanced design of ``V``
views x ``W`` world-model seeds per view x ``C`` controller seeds per world model,
``y_vwc = mu + a_v + b_vw + e_vwc``; method-of-moments estimates::

    MS_v = W C sum_v (ybar_v - ybar)^2 / (V - 1)
    MS_w = C sum_vw (ybar_vw - ybar_v)^2 / (V (W - 1))
    MS_c = sum_vwc (y_vwc - ybar_vw)^2 / (V W (C - 1))
    s2_c = MS_c,  s2_w = (MS_w - MS_c) / C,  s2_v = (MS_v - MS_w) / (W C)

shares = each component (clipped at 0) over their sum.

**How sure the split is** (:func:`nested_ratio_interval`): under the balanced normal model
``F = MS_w / MS_c`` is ``(1 + C lambda)`` times an ``F(V (W - 1), V W (C - 1))`` variable,
``lambda = s2_w / s2_c``, so ``lambda``'s exact interval is
``[(F / F_hi - 1) / C, (F / F_lo - 1) / C]`` (``F_lo``, ``F_hi`` the ``(1 -+ level) / 2``
quantiles; clipped at 0), the world model's share of a run's within-view variance
``rho_w = lambda / (1 + lambda)`` maps it monotonically, and ``P(F(df_w, df_c) >= F)``
tests ``s2_w = 0``.

**Where to spend a run's seconds** (:func:`controllers_per_world_model`): a view's score
as the mean of ``k`` controllers trained on one world model has variance
``s2_w + s2_c / k`` and costs ``t_w + k t_c``, so against ``standard`` (``k = 1``) its
noise variance times seconds is::

    r(k) = (lambda + 1 / k) (t_w + k t_c) / ((lambda + 1) (t_w + t_c))

minimised at ``k* = sqrt(t_w / (lambda t_c))`` (the two-stage sampling optimum), and
``r(k) >= t_c / (t_w + t_c)`` whatever ``k`` and ``lambda``: a world model's fixed cost
bounds what more controllers can buy. ``r`` increases with ``lambda`` for ``k > 1``, so
``lambda``'s interval maps to ``r``'s.

**Fewer CMA-ES generations** (:func:`truncated_score`): a run's logged evaluations up to
generation ``G`` are exactly what the same run with ``budget.generations = G`` logs (the
CMA-ES trajectory, the evaluations and their seeds do not depend on the total; tested at
``smoke``), so the committed ``standard`` runs give the score of every shorter budget of
the same world model without computing anything: the top-quartile mean of the
evaluations logged at generations ``<= G`` (``G = 0``: the reward-model start). With
``t(G) = t_world + t_controller G / G_standard`` (stage seconds), its within-view variance
``s2(G)`` prices it: ``s2(G) t(G)``, the noise variance times seconds that a mean of
``n`` runs divides by ``n`` (:func:`noise_cost`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats

from vpopt.stats.variance import variance_share


def _spearman_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Spearman correlation of each row of ``a`` with the same row of ``b``, ``(S, n)``
    -> ``(S,)`` (Pearson of average ranks, as ``scipy.stats.spearmanr``)."""
    ra, rb = stats.rankdata(a, axis=1), stats.rankdata(b, axis=1)
    ra, rb = ra - ra.mean(axis=1, keepdims=True), rb - rb.mean(axis=1, keepdims=True)
    den = np.sqrt((ra ** 2).sum(axis=1) * (rb ** 2).sum(axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return (ra * rb).sum(axis=1) / den


def _common(rung: Mapping[Any, float], standard: Mapping[Any, Sequence[float]]) -> list:
    keys = [k for k in standard if k in rung and len(standard[k]) > 0]
    if len(keys) < 3:
        raise ValueError(f"need at least 3 views both sides have, got {len(keys)}")
    return keys


def ceiling(groups: Sequence[Sequence[float]], sims: int = 2000, seed: int = 0
            ) -> dict[str, float]:
    """The most a perfect score could correlate with these groups' means (module doc):
    ``{"icc", "icc_high", "pearson", "spearman", "spearman_at_icc_high"}``."""
    share = variance_share(groups)
    n = np.array([len(g) for g in groups], dtype=float)
    rng = np.random.default_rng(seed)

    def pearson(icc: float) -> float:
        return float(np.sqrt(icc / (icc + (1.0 - icc) * np.mean(1.0 / n)))) if icc > 0 else 0.0

    def spearman(icc: float) -> float:
        if icc <= 0:
            return 0.0
        a = rng.normal(0.0, np.sqrt(icc), (sims, n.size))
        obs = a + rng.normal(0.0, 1.0, a.shape) * np.sqrt((1.0 - icc) / n)
        return float(np.median(_spearman_rows(a, obs)))

    return {"icc": share.icc, "icc_high": share.high, "pearson": pearson(share.icc),
            "spearman": spearman(share.icc), "spearman_at_icc_high": spearman(share.high)}


def agreement(rung: Mapping[Any, float], standard: Mapping[Any, Sequence[float]],
              n_boot: int = 2000, seed: int = 0) -> dict[str, Any]:
    """Spearman of ``rung`` (view -> mean score) with ``standard``'s view means, its p and
    bootstrap 95% interval, and the ceiling over the same views (module doc)."""
    keys = _common(rung, standard)
    x = np.array([rung[k] for k in keys], dtype=float)
    y = np.array([np.mean(standard[k]) for k in keys], dtype=float)
    rho, p = stats.spearmanr(x, y)
    idx = np.random.default_rng(seed).integers(0, len(keys), (n_boot, len(keys)))
    boots = _spearman_rows(x[idx], y[idx])
    low, high = np.percentile(boots[np.isfinite(boots)], [2.5, 97.5])
    groups = [list(standard[k]) for k in keys if len(standard[k]) >= 2]
    return {"views": len(keys), "spearman": float(rho), "p": float(p), "low": float(low),
            "high": float(high), "ceiling": ceiling(groups, seed=seed)}


def spread(groups: Mapping[Any, Sequence[float]]) -> dict[str, Any] | None:
    """Seed sd (within-view) and ICC [95% CI] over the groups with >= 2 runs; None if
    fewer than two such groups."""
    full = [list(v) for v in groups.values() if len(v) >= 2]
    if len(full) < 2:
        return None
    try:
        share = variance_share(full)
    except ValueError:
        return None
    return {"views": len(full), "runs": sum(len(g) for g in full), "seed_sd": share.within_sd,
            "icc": share.icc, "icc_low": share.low, "icc_high": share.high,
            "p": share.p_value}


def nested_components(y: np.ndarray) -> dict[str, float]:
    """Variance components of a balanced ``(V, W, C)`` array (module doc)."""
    y = np.asarray(y, dtype=float)
    if y.ndim != 3 or min(y.shape) < 2 or not np.all(np.isfinite(y)):
        raise ValueError(f"need a finite (views, world seeds, controller seeds) array with "
                         f"every size >= 2, got shape {y.shape}")
    v, w, c = y.shape
    m_vw, m_v, m = y.mean(axis=2), y.mean(axis=(1, 2)), y.mean()
    ms_v = w * c * np.sum((m_v - m) ** 2) / (v - 1)
    ms_w = c * np.sum((m_vw - m_v[:, None]) ** 2) / (v * (w - 1))
    ms_c = np.sum((y - m_vw[:, :, None]) ** 2) / (v * w * (c - 1))
    comp = {"view": (ms_v - ms_w) / (w * c), "world_model": (ms_w - ms_c) / c,
            "controller": ms_c}
    total = sum(max(x, 0.0) for x in comp.values())
    out = {f"var_{k}": float(x) for k, x in comp.items()}
    out.update({f"share_{k}": float(max(x, 0.0) / total) if total > 0 else 0.0
                for k, x in comp.items()})
    return out


def nested_ratio_interval(y: np.ndarray, level: float = 0.95) -> dict[str, float]:
    """The exact interval of ``lambda = s2_w / s2_c`` and of ``rho_w`` for a balanced
    ``(V, W, C)`` array, and the F test of ``s2_w = 0`` (module doc)."""
    y = np.asarray(y, dtype=float)
    nested_components(y)  # the same shape and finiteness checks
    v, w, c = y.shape
    df_w, df_c = v * (w - 1), v * w * (c - 1)
    ms_w = c * np.sum((y.mean(axis=2) - y.mean(axis=(1, 2))[:, None]) ** 2) / df_w
    ms_c = np.sum((y - y.mean(axis=2, keepdims=True)) ** 2) / df_c
    f = float(ms_w / ms_c) if ms_c > 0 else float("inf")
    f_lo, f_hi = stats.f.ppf([(1 - level) / 2, (1 + level) / 2], df_w, df_c)
    lam = (max((f - 1) / c, 0.0), max((f / f_hi - 1) / c, 0.0), max((f / f_lo - 1) / c, 0.0))
    share = [1.0 if np.isinf(x) else x / (1 + x) for x in lam]  # no controller noise: all
    return {"f": f, "df_world_model": df_w, "df_controller": df_c, "level": level,
            "p_world_model": float(stats.f.sf(f, df_w, df_c)),
            "lambda": lam[0], "lambda_low": lam[1], "lambda_high": lam[2],
            "share_within_world_model": share[0], "share_within_world_model_low": share[1],
            "share_within_world_model_high": share[2]}


def controllers_per_world_model(lam: float, t_world: float, t_controller: float,
                                max_k: int = 32) -> dict[str, Any]:
    """``r(k)``, the noise variance times seconds of ``k`` controllers on one world model
    against ``standard``'s one, for ``k = 1..max_k``, and the best ``k`` (module doc)."""
    if not (lam >= 0 and t_world > 0 and t_controller > 0 and max_k >= 1):
        raise ValueError(f"need lam >= 0, positive seconds and max_k >= 1; got lam={lam}, "
                         f"t_world={t_world}, t_controller={t_controller}, max_k={max_k}")
    k = np.arange(1, max_k + 1)
    r = (lam + 1 / k) * (t_world + k * t_controller) / ((lam + 1) * (t_world + t_controller))
    best = int(np.argmin(r))
    return {"k": k.tolist(), "ratio": r.tolist(), "best_k": int(k[best]),
            "best_ratio": float(r[best]),
            "floor": t_controller / (t_world + t_controller)}


def truncated_score(curve: Any, generations: int, start: float | None = None) -> float:
    """The score of a run stopped after ``generations`` CMA-ES generations: the
    top-quartile mean of its ``curve`` rows ``(generation, reward)`` with generation
    ``<= generations``; ``start`` (the reward-model start's total) for 0 (module doc)."""
    from vpopt.objective.result import top_quartile_mean

    c = np.asarray(curve, dtype=float).reshape(-1, 2)
    if generations == 0:
        if start is None:
            raise ValueError("generation 0 is the controller's start: pass start")
        return float(start)
    kept = c[c[:, 0] <= generations, 1]
    if kept.size == 0:
        raise ValueError(f"no evaluation logged by generation {generations}; the first is "
                         f"at {c[0, 0]:g}" if len(c) else "the curve is empty")
    return top_quartile_mean(kept)


def noise_cost(groups: Mapping[Any, Sequence[float]], seconds: float) -> dict[str, float]:
    """A budget's within-view noise and its price: ``{"s2", "df", "seconds", "s2_t"}``,
    ``s2`` pooled over the views with two or more runs (``df`` degrees of freedom)."""
    reps = [np.asarray(v, dtype=float) for v in groups.values() if len(v) > 1]
    ss = float(sum(((r - r.mean()) ** 2).sum() for r in reps))
    df = int(sum(len(r) - 1 for r in reps))
    if df == 0:
        raise ValueError("noise_cost needs a view with two or more runs")
    return {"s2": ss / df, "df": df, "seconds": float(seconds), "s2_t": ss / df * seconds}
