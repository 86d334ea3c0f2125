"""Frame-level API: summaries and comparisons over a tidy table of runs.

Input layout (``runs``): one row per run with columns ``theta``, ``phi`` (degrees),
``seed`` and ``score`` (the run's top-25% mean reward, the paper's Table III), plus
optional columns (``radius`` is checked; others are ignored). Runs are grouped into
viewpoints by ``viewpoint_key(theta, phi)`` at a resolution of ``KEY_RESOLUTION``
(0.001 degree), which matches ``Viewpoint.label()`` for angles on that grid; two
different angles that share a key are refused, never merged. A viewpoint's runs must
have distinct seeds and one radius. Output frames list viewpoints
in the paper's order: by ``phi``, then ``theta``.
"""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
from scipy import stats
from statsmodels.stats.multitest import multipletests

from vpopt.stats import effects, power
from vpopt.stats._checks import (
    RngLike,
    as_generator,
    as_scores,
    check_choice,
    check_number,
    check_probability,
)
from vpopt.stats.choices import CORRECTIONS, DEFAULT_INTERVAL, DEFAULT_TEST
from vpopt.stats.hypothesis import compare
from vpopt.stats.intervals import coverage_warning, join_warnings, mean_interval
from vpopt.stats.results import Comparison, Interval, to_frame

RUN_COLUMNS = ("theta", "phi", "seed", "score")


#: Degrees: viewpoint keys print angles rounded to this (3 decimals).
KEY_RESOLUTION = 0.001


def _angle_text(value: float) -> str:
    text = f"{round(value, 3) + 0.0:.3f}".rstrip("0").rstrip(".")
    return "0" if text == "-0" else text


def viewpoint_key(theta: float, phi: float) -> str:
    """Stable label ``"theta=45 phi=30"`` at 0.001 degree resolution.

    ``theta`` (pan) is reduced to [0, 360) like ``Viewpoint``; ``phi`` (tilt) must be in
    (0, 90]. Raises ``ValueError`` naming the value for non-numbers (strings, booleans),
    NaN/infinite angles or a tilt outside (0, 90].
    """
    t, p = check_number(theta, "theta"), check_number(phi, "phi")
    if not 0.0 < p <= 90.0:
        raise ValueError(f"phi (tilt) must be in (0, 90] degrees, got {phi!r}")
    t = round(t % 360.0, 3)
    if t >= 360.0:  # -1e-17 % 360 rounds up to 360, and so does 359.9996
        t = 0.0
    return f"theta={_angle_text(t)} phi={_angle_text(p)}"


def check_frame(frame, columns: tuple[str, ...], what: str) -> pd.DataFrame:
    """A copy of ``frame`` with a ``key`` column, after checking columns and values."""
    if not isinstance(frame, pd.DataFrame):
        raise ValueError(f"{what} must be a pandas DataFrame, got {type(frame).__name__}")
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise ValueError(f"{what} is missing column(s) {missing}; it has {list(frame.columns)}")
    if frame.empty:
        raise ValueError(f"{what} is empty: no runs to analyse")
    out = frame.copy()
    for col in columns:
        if col == "seed":  # seeds may be labels ("s0"), but not missing
            bad = out[col].isna().to_numpy()
        else:
            _refuse_text_and_bools(out[col], col, what)
            num = pd.to_numeric(out[col], errors="coerce")
            bad = ~np.isfinite(num.to_numpy(dtype=float))
            out[col] = num
        if bad.any():
            rows = out.index[bad][:5].tolist()
            raise ValueError(f"{what}: column {col!r} has {int(bad.sum())} NaN/non-numeric/"
                             f"infinite value(s), first at rows {rows}")
    out["key"] = [viewpoint_key(t, p) for t, p in zip(out["theta"], out["phi"], strict=True)]
    # theta as in the key ([0, 360)), so -90 and 270 sort and print as one viewpoint
    out["theta"] = (out["theta"] % 360.0).where(lambda t: t < 360.0, 0.0) + 0.0
    _refuse_key_collisions(out, what)
    return out


def _refuse_text_and_bools(column: pd.Series, col: str, what: str) -> None:
    """Numeric columns hold numbers: ``"3.5"`` or ``True`` is a data error, not a score."""
    if pd.api.types.is_bool_dtype(column):
        raise ValueError(f"{what}: column {col!r} holds booleans, not numbers")
    if pd.api.types.is_numeric_dtype(column):
        return
    odd = [v for v in column if isinstance(v, str | bool | np.bool_)]
    if odd:
        raise ValueError(f"{what}: column {col!r} holds {len(odd)} string/boolean value(s), "
                         f"e.g. {odd[0]!r}; convert them to numbers first")


def _refuse_key_collisions(out: pd.DataFrame, what: str) -> None:
    """Two angles that differ by more than float noise must not share a 0.001 degree key."""
    exact = out[["theta", "phi"]].round(9).drop_duplicates()
    keys = [viewpoint_key(t, p) for t, p in zip(exact["theta"], exact["phi"], strict=True)]
    clash = pd.Series(keys).duplicated(keep=False).to_numpy()
    if clash.any():
        pairs = exact[clash].values.tolist()[:2]
        raise ValueError(f"{what}: viewpoints {pairs} differ by less than {KEY_RESOLUTION} "
                         f"degree but are not equal (both key {keys[int(np.argmax(clash))]}); "
                         "round the angles to 0.001 degree or keep them apart")


def check_runs(runs) -> pd.DataFrame:
    """Validated copy of ``runs`` with a ``key`` column; ``ValueError`` on bad input."""
    out = check_frame(runs, RUN_COLUMNS, "runs")
    dup = out.duplicated(["key", "seed"], keep=False)
    if dup.any():
        first = out.loc[dup, ["key", "seed"]].iloc[0].tolist()
        raise ValueError(f"runs has {int(dup.sum())} rows repeating a (viewpoint, seed), e.g. "
                         f"{first}; filter to one budget/objective first")
    if "radius" in out.columns:
        spread = out.groupby("key")["radius"].nunique(dropna=False)
        if (spread > 1).any():
            raise ValueError(f"viewpoint(s) {spread.index[spread > 1].tolist()} mix radii; "
                             "compare one radius at a time")
    return out


def viewpoint_groups(runs, min_n: int = 2) -> dict[str, pd.DataFrame]:
    """``{key: that viewpoint's rows}`` ordered by (phi, theta); each has >= ``min_n`` runs."""
    out = check_runs(runs)
    groups: dict[str, pd.DataFrame] = {}
    first = out.groupby("key", sort=False)[["phi", "theta"]].first().sort_values(["phi", "theta"])
    for key in first.index:
        g = out[out["key"] == key]
        if len(g) < min_n:
            raise ValueError(f"viewpoint {key} has {len(g)} run(s); at least {min_n} are needed")
        groups[key] = g
    return groups


def _seed_text(seeds) -> str:
    def one(s):
        if isinstance(s, float | np.floating) and float(s).is_integer():
            return str(int(s))
        return str(s)

    return ",".join(one(s) for s in sorted(seeds, key=lambda s: (str(type(s)), s)))


def summarize(runs: pd.DataFrame, method: str = DEFAULT_INTERVAL, confidence: float = 0.95,
              rng: RngLike = None) -> pd.DataFrame:
    """One row per viewpoint: theta, phi, key, n, mean, median, iqm, std, low, high, method,
    warning, seeds (comma-separated), confidence (and radius when ``runs`` has it).

    ``low``/``high`` bound the mean (``mean_interval`` with ``method``); ``std`` uses ddof=1.
    """
    gen = as_generator(rng)
    rows = []
    for key, g in viewpoint_groups(runs).items():
        x = as_scores(g["score"], f"scores of {key}")
        ci = mean_interval(x, method, confidence, rng=gen)
        row = {"theta": float(g["theta"].iloc[0]), "phi": float(g["phi"].iloc[0])}
        if "radius" in g.columns:
            row["radius"] = float(g["radius"].iloc[0])
        row.update(key=key, n=int(x.size), mean=float(x.mean()), median=float(np.median(x)),
                   iqm=effects.iqm(x), std=float(x.std(ddof=1)), low=ci.low, high=ci.high,
                   confidence=ci.confidence, method=ci.method, warning=ci.warning,
                   seeds=_seed_text(g["seed"].tolist()))
        rows.append(row)
    return pd.DataFrame(rows)


def _resolve_pairs(keys: list[str], pairs) -> list[tuple[str, str]]:
    if pairs is None:
        return list(itertools.combinations(keys, 2))
    out = []
    for pair in pairs:
        ka, kb = pair
        for k in (ka, kb):
            if k not in keys:
                raise ValueError(f"pair {pair!r}: no viewpoint {k!r} in runs; have {keys}")
        if ka == kb:
            raise ValueError(f"pair {pair!r} compares a viewpoint with itself")
        out.append((ka, kb))
    if not out:
        raise ValueError("pairs is empty: nothing to compare")
    return out


def adjust(p_values, correction: str = "holm", alpha: float = 0.05) -> np.ndarray:
    """Adjusted p-values (statsmodels ``multipletests``); ``"none"`` returns them unchanged."""
    correction = check_choice(correction, CORRECTIONS, "correction")
    p = as_scores(p_values, "p_values", min_n=1)
    outside = (p < 0) | (p > 1)
    if outside.any():
        raise ValueError(f"p_values must be in [0, 1], got {p[outside][0]!r} at position "
                         f"{int(np.flatnonzero(outside)[0])}")
    if correction == "none":
        return p.copy()
    return multipletests(p, alpha=alpha, method=correction)[1]


def pairwise(runs: pd.DataFrame, test: str = DEFAULT_TEST, correction: str = "holm",
             alpha: float = 0.05, rng: RngLike = None, pairs=None) -> pd.DataFrame:
    """One ``Comparison`` row per pair of viewpoints (all pairs, or ``pairs`` of keys).

    ``p_adjusted`` is corrected across the rows (Holm by default; ``"bonferroni"``,
    ``"fdr_bh"``, ``"none"``); ``significant`` is ``p_adjusted < alpha``. With
    ``test="paired"`` runs are matched by seed. Columns: ``Comparison.to_record()``.
    """
    check_choice(correction, CORRECTIONS, "correction")
    gen = as_generator(rng)
    groups = viewpoint_groups(runs)
    if len(groups) < 2:
        raise ValueError(f"pairwise needs at least two viewpoints; runs has one: {list(groups)}")
    results: list[Comparison] = []
    for ka, kb in _resolve_pairs(list(groups), pairs):
        ga, gb = groups[ka], groups[kb]
        results.append(compare(ga["score"].to_numpy(), gb["score"].to_numpy(), test, alpha,
                               rng=gen, names=(ka, kb), seeds_a=ga["seed"].tolist(),
                               seeds_b=gb["seed"].tolist()))
    for r, p in zip(results, adjust([r.p_value for r in results], correction, alpha),
                    strict=True):
        r.p_adjusted = float(p)
    out = to_frame(results)
    out["correction"] = correction
    out["significant"] = out["p_adjusted"] < alpha
    return out


def many_to_one(runs: pd.DataFrame, baseline: tuple[float, float], alpha: float = 0.05,
                rng: RngLike = None, power_target: float = 0.8) -> pd.DataFrame:
    """Every other viewpoint against ``baseline`` = (theta, phi): Dunnett's test.

    ``scipy.stats.dunnett`` (pooled variance across all viewpoints, normal errors) gives
    p-values and simultaneous ``1 - alpha`` intervals already adjusted for the family, so
    ``p_adjusted == p_value``. Power and detectable differences use the two-sample t at
    alpha / k (Bonferroni over the k comparisons), slightly pessimistic for Dunnett.
    """
    alpha = check_probability(alpha, "alpha")
    if isinstance(baseline, str | bytes) or not hasattr(baseline, "__len__") or len(
            baseline) != 2:
        raise ValueError(f"baseline must be a (theta, phi) pair in degrees, got {baseline!r}")
    groups = viewpoint_groups(runs)
    base = viewpoint_key(*baseline)
    if base not in groups:
        raise ValueError(f"baseline {base} is not among the viewpoints {list(groups)}")
    others = [k for k in groups if k != base]
    if not others:
        raise ValueError("many_to_one needs at least one viewpoint besides the baseline")
    samples = [groups[k]["score"].to_numpy(dtype=float) for k in others]
    control = groups[base]["score"].to_numpy(dtype=float)
    res = stats.dunnett(*samples, control=control, rng=as_generator(rng))
    if not (np.all(np.isfinite(res.statistic)) and np.all(np.isfinite(res.pvalue))):
        raise ValueError("Dunnett's test is undefined: the viewpoints' pooled spread is zero")
    ci = res.confidence_interval(confidence_level=1 - alpha)
    rows = []
    for i, (key, x) in enumerate(zip(others, samples, strict=True)):
        rows.append(_dunnett_row(key, base, x, control, float(res.statistic[i]),
                                 float(res.pvalue[i]), float(ci.low[i]), float(ci.high[i]),
                                 alpha, power_target, len(others)))
    out = to_frame(rows)
    out["significant"] = out["p_adjusted"] < alpha
    return out


def _dunnett_row(key, base, x, control, stat, p, low, high, alpha, power_target, k):
    n = min(x.size, control.size)
    diff = Interval(float(x.mean() - control.mean()), low, high, 1 - alpha, "dunnett", n,
                    join_warnings(coverage_warning("dunnett", n, "difference")))
    g, g_low, g_high = effects.hedges_g_interval(x, control, 1 - alpha)
    sd = effects.pooled_sd(x, control)
    pw = power.power_two_sample(diff.estimate / sd, x.size, control.size, alpha / k)
    mdd = power.min_detectable_difference(x.size, sd, alpha / k, power_target, n_b=control.size)
    return Comparison(
        a=key, b=base, test="dunnett", statistic=stat, p_value=p, p_adjusted=p, difference=diff,
        hedges_g=g, hedges_g_low=g_low, hedges_g_high=g_high,
        prob_improvement=effects.prob_improvement(x, control),
        cliffs_delta=effects.cliffs_delta(x, control), n_a=int(x.size), n_b=int(control.size),
        power=float(pw), min_detectable_difference=float(mdd),
        underpowered=bool(pw < power_target), alpha=alpha, power_target=power_target,
        note=f"power from the two-sample t at alpha/{k} (Bonferroni approximation)",
    )
