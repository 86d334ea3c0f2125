"""The answer after the evidence: which confirmed viewpoint a study names, and which tie it.

Two pure functions on confirm-stage scores (``{label: [score per seed]}``, every label
run on the same seeds, so comparisons are paired by seed):

:func:`as_good_as_best`
    Multiple comparison with the best (Hsu's MCB in its Bonferroni form). Label ``i`` is
    *as good as the best* unless some other label ``j`` is better than it by a one-sided
    test (the paired bootstrap-t by default) at level ``alpha / (k - 1)``. Whatever the true means,
    the truly best viewpoint is in the set with probability at least ``1 - alpha``
    (familywise: it is dropped only if one of its ``k - 1`` one-sided tests rejects a
    true null). One-sided p-values come from :func:`vpopt.stats.compare`'s two-sided
    ones (halved in the observed direction).

:func:`decide`
    The study's answer. The candidates are tested against the baseline (two-sided, the
    ``compare`` test, Holm-corrected over the candidates with
    :func:`vpopt.stats.adjust`, since the best of several is tested). Verdicts:

    - ``candidate``: the candidate with the best confirmed mean beats the baseline
      (higher mean, adjusted p < alpha). The answer is that candidate.
    - ``baseline``: the baseline's confirmed mean is the best of all. The answer is the
      baseline; the statement says whether its lead over the best candidate is
      significant and, where it is not, the smallest difference the seeds could detect.
    - ``tie``: a candidate has the higher mean but no candidate is distinguishable from
      the baseline. The answer is the baseline: nothing confirmed beats the paper's
      viewpoint, so the study does not replace it. The statement gives the smallest
      difference these seeds could detect (``compare``'s ``min_detectable_difference``).
    - ``no-baseline``: no baseline was confirmed; the best confirmed mean is the answer.

Neither function draws random numbers unless the chosen test resamples (then ``rng`` is
used as given; the caller owns it).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vpopt import stats

POWER = 0.8


def _compare(a: list[float], b: list[float], names: tuple[str, str], seeds: list[int],
             test: str, alpha: float, rng: Any) -> dict[str, Any] | None:
    try:
        paired = {"seeds_a": seeds, "seeds_b": seeds} if test in stats.PAIRED_TESTS else {}
        return stats.compare(a, b, test=test, alpha=alpha, power_target=POWER, names=names,
                             rng=rng, **paired).to_dict()
    except ValueError:  # zero spread, too few seeds: no test, hence no evidence
        return None


def _one_sided(comp: dict[str, Any] | None) -> float:
    """p of "a is better than b" from a two-sided comparison (1 when untestable)."""
    if comp is None or not np.isfinite(comp["p_value"]):
        return 1.0
    p = float(comp["p_value"])
    return p / 2.0 if comp["difference"]["estimate"] > 0 else 1.0 - p / 2.0


def as_good_as_best(scores: dict[str, list[float]], seeds: list[int], *,
                    alpha: float = 0.05, test: str = stats.DEFAULT_PAIRED_TEST,
                    rng: Any = None) -> dict[str, Any]:
    """The labels not significantly worse than the best (module docstring).

    Returns ``{"members", "best", "alpha", "level", "method", "excluded"}``;
    ``excluded`` maps each dropped label to the rival that beat it and that test's
    one-sided p. With one label, it is the set.
    """
    means = {k: float(np.mean(v)) for k, v in scores.items()}
    best = max(means, key=means.get)
    k = len(scores)
    level = alpha / max(k - 1, 1)
    members, excluded = [], {}
    for i in sorted(scores, key=means.get, reverse=True):
        beaten = None
        for j in scores:
            if j == i or means[j] <= means[i]:
                continue
            p = _one_sided(_compare(scores[j], scores[i], (j, i), seeds, test, alpha, rng))
            if p < level and (beaten is None or p < beaten[1]):
                beaten = (j, p)
        if beaten is None:
            members.append(i)
        else:
            excluded[i] = {"by": beaten[0], "p_one_sided": beaten[1]}
    return {"members": members, "best": best, "alpha": alpha, "level": level,
            "method": f"multiple comparison with the best: one-sided {test} tests against "
                      f"every better viewpoint at alpha/(k-1) = {level:.3g} (Bonferroni, "
                      f"k = {k}); familywise alpha {alpha:g}",
            "excluded": excluded}


def decide(candidates: dict[str, list[float]], baseline: tuple[str, list[float]] | None,
           seeds: list[int], *, alpha: float = 0.05, test: str = stats.DEFAULT_PAIRED_TEST,
           rng: Any = None) -> dict[str, Any]:
    """The decided answer: ``{"label", "verdict", "comparison", "p_adjusted", ...}``.

    ``candidates`` must not contain the baseline's viewpoint under another label (the
    caller merges duplicates). ``comparison`` is the chosen candidate's (or, for a
    ``baseline`` verdict, the best candidate's) ``compare`` against the baseline.
    """
    if not candidates and baseline is None:
        raise ValueError("decide needs at least one confirmed viewpoint")
    means = {k: float(np.mean(v)) for k, v in candidates.items()}
    top = max(means, key=means.get) if means else None
    if baseline is None:
        return {"label": top, "verdict": "no-baseline", "comparison": None,
                "p_adjusted": None, "n_tested": 0}
    name, base = baseline
    comps = {k: _compare(v, base, (k, name), seeds, test, alpha, rng)
             for k, v in candidates.items()}
    tested = [k for k in candidates if comps[k] is not None]
    raw = [comps[k]["p_value"] for k in tested]
    adjusted = dict(zip(tested, stats.adjust(raw, "holm", alpha), strict=True)) if raw else {}
    out = {"comparison": comps.get(top), "p_adjusted": adjusted.get(top),
           "n_tested": len(tested), "correction": "holm"}
    mdd = (out["comparison"] or {}).get("min_detectable_difference")
    out["min_detectable"] = float(mdd) if mdd is not None else None
    out["significant"] = adjusted.get(top, 1.0) < alpha
    if top is None or means[top] <= float(np.mean(base)):
        return {"label": name, "verdict": "baseline", **out}
    if out["significant"]:
        return {"label": top, "verdict": "candidate", **out}
    return {"label": name, "verdict": "tie", **out}


def _iv(iv: dict[str, Any]) -> str:
    return f"{iv['estimate']:.3f} [{iv['low']:.3f}, {iv['high']:.3f}]"


def _diff(comp: dict[str, Any], p_adjusted: float | None, n_tested: int) -> str:
    d = comp["difference"]
    text = (f"{d['estimate']:+.3f} [{d['low']:+.3f}, {d['high']:+.3f}] "
            f"({comp['test']} test, p = {comp['p_value']:.3g}")
    if p_adjusted is not None and n_tested > 1:
        text += f", Holm-adjusted over {n_tested} candidates p = {p_adjusted:.3g}"
    return text + ")"


def statement(decision: dict[str, Any], where: dict[str, str],
              intervals: dict[str, dict[str, Any]], n_seeds: int, baseline_name: str) -> str:
    """The decision in plain words.

    ``where`` maps labels to "θ = …, φ = …" text, ``intervals`` labels to their
    ``mean_interval`` dicts, ``baseline_name`` names the baseline for a reader ("the
    paper's best grid viewpoint, d"). The top candidate is the comparison's ``a``.
    """
    verdict, label = decision["verdict"], decision["label"]
    comp = decision.get("comparison")
    mean = f"confirmed mean {_iv(intervals[label])} over {n_seeds} seeds"
    if verdict == "no-baseline":
        return f"{where[label]} ({label}) has the best {mean}; no baseline was confirmed."
    top = comp["a"] if comp else None
    vs = _diff(comp, decision.get("p_adjusted"), decision["n_tested"]) if comp else ""
    if verdict == "candidate":
        return (f"{where[label]} ({label}) beats {baseline_name} by {vs}; its {mean}.")
    if verdict == "baseline":
        head = f"{baseline_name} ({where[label]}) has the best {mean}."
        if not comp:
            return head
        if decision.get("significant"):
            return f"{head} The best candidate, {where[top]}, is worse by {vs}."
        return (f"{head} It is not distinguishable from the candidates at this budget and "
                f"seed count{_detectable(decision, comp)}: the best candidate, {where[top]}, "
                f"differs by {vs}.")
    return (f"No candidate is distinguishable from {baseline_name} at this budget and "
            f"seed count{_detectable(decision, comp)}. The best candidate, {where[top]}, "
            f"differs by {vs}. The answer stays {baseline_name} ({where[label]}), {mean}.")


def _detectable(decision: dict[str, Any], comp: dict[str, Any]) -> str:
    mdd = decision.get("min_detectable")
    return (f"; the smallest difference these seeds could detect is {mdd:.3f} "
            f"({POWER:.0%} power, {comp['test']} test, alpha {comp['alpha']:g})"
            if mdd is not None else "")
