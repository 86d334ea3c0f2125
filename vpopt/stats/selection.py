"""Ranking and selection with an indifference zone: name the best candidate, decided.

Layout: ``scores[i][j]`` is candidate ``i``'s score on the study's ``j``-th seed (higher
is better). Column ``j`` is the same seed for every candidate, so comparisons are paired
(a per-seed effect shared by the candidates cancels in ``X_ij - X_lj``). A candidate
eliminated after ``r`` seeds keeps its ``r`` scores. :func:`select` is a pure function
of that table: it replays the procedure from seed 1 on every call, so a table grown one
seed at a time and the same table passed at once give the same eliminations.

``rule="sequential"`` (default): the fully sequential procedure KN of Kim & Nelson
(2001, ACM TOMACS 11(3)), which allows common random numbers (here: common seeds).
With ``k`` candidates, indifference zone ``delta`` and a first stage of ``n0`` seeds::

    S2_il = 1/(n0-1) sum_{j<=n0} (X_ij - X_lj - (mean_i(n0) - mean_l(n0)))^2
    eta   = ((2 alpha / (k-1)) ** (-2 / (n0-1)) - 1) / 2,      h2 = 2 eta (n0-1)

At stage ``r >= n0`` (every survivor has ``r`` seeds) survivor ``i`` is eliminated when
for some other survivor ``l``::

    sum_{j<=r} (X_ij - X_lj) < min(0, -h2 S2_il / (2 delta) + delta r / 2)

(``mean_i(r) < mean_l(r) - W_il(r)``, ``W_il(r) = max(0, delta/(2r) (h2 S2_il/delta^2
- r))``); the race stops when one survivor is left. A pair's continuation region closes
at ``r >= h2 S2_il / delta^2`` (the larger mean wins), so the race takes at most
``max(n0, ceil(h2 max S2 / delta^2))`` seeds per candidate (``Selection.max_stage``).
Guarantee (Kim & Nelson 2001, Theorem 1; normal scores, any correlation between
candidates): if the best true mean leads every other by at least ``delta``, ``chosen``
is the best with probability >= ``1 - alpha``; otherwise ``chosen`` should be within
``delta`` of the best with that probability (not proved for KN in general: measured,
``benchmarks/bench_select.py``, docs/statistics.md "Decisions").

Robust variance (``variance="running-max"``, default): failed runs form a long lower
tail and a run can stay stuck near an image-blind value; a first stage that misses such
runs underestimates ``S2_il`` and drops the best too early (KN as published chose
correctly 92% of the time, target 95%, when runs get stuck 5% (best) vs 25% (others) of
the time). At stage ``r`` the default uses ``max(S2_il(n0), variance of all r paired
differences)``: never narrower than KN, widening when later seeds reveal stuck runs
(the variance updates of KN++, Kim & Nelson 2006, with KN's first-stage ``h2``).
``variance="first-stage"`` is KN exactly.

``rule="fixed"``: the Bonferroni two-stage design with common seeds (Nelson & Matejcik
1995, Management Science 41(12), after Clark & Yang 1986): after the first stage
``t = t_{1 - alpha/(k-1), n0-1}``, ``S2 = max_{i != l} S2_il``, and every candidate gets
``N = max(n0, ceil(t^2 S2 / delta^2))`` seeds; ``chosen`` is the largest mean at ``N``.
Stein's two-stage t and Bonferroni over the ``k - 1`` comparisons with the best give it
the same guarantee, with ``N`` fixed before any candidate is compared.

Endings (``Selection.reason``): ``"selected"``, one survivor; ``"equivalent"``, the
chosen (largest mean) and others the procedure never separated from it are all in
``survivors`` (KN: removed at the last stage only by the sign of the difference, their
pair's region having closed; fixed: not eliminated at ``N``), each shown within
``delta`` of the chosen: ``mean_c - mean_i + sqrt(h2 S2_ci / r) <= delta`` (fixed:
``t sqrt(S2_ci / N)`` for the band); any other is eliminated;
``"max_seeds"``, the cap reached with several survivors: ``chosen`` is ``None`` (no
guarantee) and ``leader`` the largest mean.

Why written here: no maintained Python library implements KN as a pure function of a
score table with paired variances: sim-tools (TomMonks/sim-tools) has KN/KN++ classes
that own the sampling loop through a simulation-model callback (its KN++ adds the two
variances, no pairing); PyPRS has parallel procedures (GSP, PASS, knockout tournaments)
on Ray; scipy and statsmodels have none.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from scipy import stats

from vpopt.stats._checks import (
    as_scores,
    check_choice,
    check_number,
    check_positive_int,
    check_probability,
)

RULES, VARIANCES = ("sequential", "fixed"), ("running-max", "first-stage")
REASONS = ("selected", "equivalent", "max_seeds")
#: First-stage seeds per candidate (Kim & Nelson's experiments use 10); n0 = 8 to 16
#: all met the targets (docs/statistics.md, "Decisions": table "First-stage size n0").
DEFAULT_N0 = 10
RUNNING, SELECTED, EQUIVALENT, MAX_SEEDS, INVALID = 0, 1, 2, 3, -1  # race status
_REASON = dict(zip((SELECTED, EQUIVALENT, MAX_SEEDS), REASONS, strict=True))


def kn_constants(k: int, n0: int, alpha: float) -> tuple[float, float]:
    """KN's ``(eta, h2)`` for ``k`` candidates, first stage ``n0``, level ``alpha``."""
    eta = 0.5 * ((2.0 * alpha / (k - 1)) ** (-2.0 / (n0 - 1)) - 1.0)
    return eta, 2.0 * eta * (n0 - 1)


def bonferroni_t(k: int, n0: int, alpha: float) -> float:
    """The fixed design's ``t_{1 - alpha/(k-1), n0-1}``."""
    return float(stats.t.isf(alpha / (k - 1), n0 - 1))


def first_stage_variances(x: np.ndarray, n0: int) -> np.ndarray:
    """``S2_il`` from the first ``n0`` columns: ``(..., k, k)`` for ``x`` of ``(..., k, n)``."""
    d = x[..., :, None, :n0] - x[..., None, :, :n0]
    return d.var(axis=-1, ddof=1)


class Race(NamedTuple):
    """Per replicate: ``status`` (RUNNING, ..., INVALID), ``stage`` last screened (0: none),
    ``elim`` stage of elimination (0: none), ``tied`` removed at the last stage by sign
    alone (reported as survivors), ``chosen`` (-1: none), ``active``, ``s2`` last used."""

    status: np.ndarray
    stage: np.ndarray
    elim: np.ndarray
    tied: np.ndarray
    chosen: np.ndarray
    active: np.ndarray
    s2: np.ndarray


def _screen(c_r, s2, active, r, h2, delta):
    """One KN screening: ``(out, by_boundary, open_pairs)`` masks at stage ``r``."""
    k = active.shape[1]
    d = c_r[:, :, None] - c_r[:, None, :]
    bound = np.minimum(0.0, delta * r / 2.0 - h2 * s2 / (2.0 * delta))
    pairs = active[:, :, None] & active[:, None, :] & ~np.eye(k, dtype=bool)
    cross = pairs & (d < bound)
    return cross.any(axis=2), (cross & (bound < 0)).any(axis=2), pairs & (bound < 0)


def race(x, n0: int, h2: float, delta: float, variance: str = "running-max",
         max_seeds: int | None = None, lengths=None) -> Race:
    """KN on ``x`` of shape ``(reps, k, n)`` (NaN past each ``lengths[rep, i]``).

    Vectorised over replicates; ``lengths`` defaults to ``n`` for everyone (a simulated
    full table). A replicate whose survivor lacks seed ``r`` while another candidate has
    it is INVALID; one where nobody has seed ``r`` is RUNNING (waiting for it).
    """
    reps, k, n = x.shape
    lengths = np.full((reps, k), n) if lengths is None else np.asarray(lengths)
    x0 = np.where(np.isnan(x), 0.0, x)
    csum = np.cumsum(x0, axis=-1)
    d0 = x0[:, :, None, :n0] - x0[:, None, :, :n0]
    s1, s2sum, s20 = d0.sum(axis=-1), (d0 * d0).sum(axis=-1), d0.var(axis=-1, ddof=1)
    status, stage = np.full(reps, RUNNING), np.zeros(reps, dtype=int)
    elim, tied = np.zeros((reps, k), dtype=int), np.zeros((reps, k), dtype=bool)
    active, s2 = np.ones((reps, k), dtype=bool), s20.copy()
    last = n if max_seeds is None else min(n, max_seeds)
    for r in range(n0, last + 1):
        live = status == RUNNING
        have = lengths >= r
        lacking = (active & ~have).any(axis=1)
        status[live & lacking & have.any(axis=1)] = INVALID
        go = live & ~lacking
        if not go.any():
            break
        if r > n0 and variance == "running-max":
            dr = x0[:, :, None, r - 1] - x0[:, None, :, r - 1]
            s1 += dr
            s2sum += dr * dr
            both = go[:, None, None] & active[:, :, None] & active[:, None, :]
            s2 = np.where(both, np.maximum(s20, (s2sum - s1 * s1 / r) / (r - 1)), s2)
        out, by_boundary, _ = _screen(csum[:, :, r - 1], s2, active, r, h2, delta)
        out &= go[:, None]
        elim[out] = r
        active &= ~out
        stage[go] = r
        _finish(status, tied, active, out, by_boundary, go, csum[:, :, r - 1], s2, r, h2,
                delta)
        if max_seeds is not None and r == max_seeds:
            status[go & (status == RUNNING)] = MAX_SEEDS
    chosen = np.where(np.isin(status, (SELECTED, EQUIVALENT)), active.argmax(axis=1), -1)
    return Race(status, stage, elim, tied, chosen, active, s2)


def _finish(status, tied, active, out, by_boundary, go, c_r, s2, r, h2, delta) -> None:
    """Mark replicates that end at stage ``r`` (in place).

    A candidate removed at ``r`` by the sign alone (its pair's triangle closed) is *tied*
    with the one left only if its deficit's upper bound is within ``delta``:
    ``gap + sqrt(h2 S2_ci / r) <= delta``, the band being KN's analogue of the fixed
    design's ``t sqrt(S2_ci / N)`` (wider than the paired t's for k = 2). A sign-only
    removal with a larger bound is an ordinary elimination: the data do not show it
    within ``delta``, and calling it equivalent would claim what they contradict (the
    plain known-truth study's race closed at its first stage with the loser +1.59
    behind, band 1.20, paired p = 0.019)."""
    one = go & (active.sum(axis=1) == 1)
    rows, c = np.arange(active.shape[0]), active.argmax(axis=1)
    gap = (c_r[rows, c][:, None] - c_r) / r
    within = gap + np.sqrt(h2 * s2[rows, c] / r) <= delta
    tied[one] = (out & ~by_boundary & within)[one]
    status[one] = np.where(tied[one].any(axis=1), EQUIVALENT, SELECTED)
    # exact ties with every remaining pair's region closed: nothing can separate them
    _, _, still_open = _screen(c_r, s2, active, r, h2, delta)
    stuck = go & ~one & ~still_open.any(axis=(1, 2))
    first = np.arange(active.shape[1]) == np.argmax(active, axis=1)[:, None]
    tied[stuck] = active[stuck] & ~first[stuck]
    active[stuck] = first[stuck]
    status[stuck] = EQUIVALENT


def fixed_n(s2: np.ndarray, k: int, n0: int, alpha: float, delta: float) -> np.ndarray:
    """The fixed design's ``N = max(n0, ceil(t^2 max S2 / delta^2))`` per replicate."""
    t = bonferroni_t(k, n0, alpha)
    need = np.ceil(t * t * s2.max(axis=(-2, -1)) / delta**2 - 1e-9)
    return np.maximum(n0, need).astype(int)


def fixed_outcome(x, n_fix, s2, t: float, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """``(chosen, tied)`` of the fixed design on tables ``x`` ``(reps, k, >= N)``.

    ``chosen`` is the largest mean over the first ``N`` seeds; ``tied`` marks the others
    whose deficit's one-sided upper bound is within ``delta``:
    ``mean_c - mean_i + t sqrt(S2_ci / N) <= delta`` (as for KN, :func:`_finish`).
    """
    reps, k, _ = x.shape
    cols = np.broadcast_to((n_fix - 1)[:, None, None], (reps, k, 1))
    means = np.take_along_axis(np.cumsum(x, axis=-1), cols, axis=-1)[..., 0] / n_fix[:, None]
    chosen = means.argmax(axis=1)
    rows = np.arange(reps)
    gap = means[rows, chosen][:, None] - means
    tied = gap + t * np.sqrt(s2[rows, chosen] / n_fix[:, None]) <= delta
    tied[rows, chosen] = False
    return chosen, tied


@dataclass(frozen=True)
class Selection:
    """Where a race stands after :func:`select` (all indices are candidate positions).

    ``survivors`` are the candidates still in (when done: ``chosen`` and those never
    separated from it, see ``reason``); ``eliminated_at[i]`` is the number of seeds ``i``
    had when it was eliminated (``None``: not eliminated); ``n_seeds[i]`` the scores given,
    ``used[i]`` those the procedure read (seeds past the end of the race are ignored) and
    ``means[i]`` their mean. ``stage`` is the seeds per survivor screened so far (0
    before the first stage); ``next_n`` the seeds each survivor needs before the next call
    can progress (``None`` when done); ``max_stage`` the most seeds per candidate the race
    can take with the variances seen so far. ``h2`` (sequential) or ``t_crit`` (fixed)
    is the constant used; ``variances[i][l]`` is ``S2_il`` as last used.
    """

    rule: str
    done: bool
    reason: str | None
    chosen: int | None
    leader: int | None
    survivors: tuple[int, ...]
    eliminated_at: tuple[int | None, ...]
    n_seeds: tuple[int, ...]
    used: tuple[int, ...]
    means: tuple[float | None, ...]
    stage: int
    next_n: int | None
    max_stage: int | None
    n0: int
    delta: float
    alpha: float
    variance: str
    h2: float | None
    t_crit: float | None
    max_seeds: int | None
    variances: tuple[tuple[float, ...], ...] | None

    @property
    def k(self) -> int:
        return len(self.n_seeds)

    @property
    def eliminated(self) -> dict[int, int]:
        """``{index: seeds it had when eliminated}``."""
        return {i: e for i, e in enumerate(self.eliminated_at) if e is not None}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: tuples become lists, every number a plain int or float."""
        out = dataclasses.asdict(self)
        for key, value in out.items():
            if isinstance(value, tuple):
                out[key] = [list(v) if isinstance(v, tuple) else v for v in value]
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Selection:
        names = [f.name for f in dataclasses.fields(cls)]
        if missing := [n for n in names if n not in data]:
            raise ValueError(f"Selection.from_dict: data is missing key(s) {missing}")
        kw = {n: tuple(data[n]) if isinstance(data[n], list) else data[n] for n in names}
        if kw["variances"] is not None:
            kw["variances"] = tuple(tuple(row) for row in kw["variances"])
        return cls(**kw)


def _as_table(scores) -> list[np.ndarray]:
    if isinstance(scores, str | bytes) or not hasattr(scores, "__len__"):
        raise ValueError(f"scores must be a sequence of per-candidate score lists, "
                         f"got {scores!r:.60}")
    table = [np.zeros(0) if len(s) == 0 else as_scores(s, f"scores[{i}]", min_n=1)
             for i, s in enumerate(scores)]
    if len(table) < 2:
        raise ValueError(f"scores must hold at least 2 candidates, got {len(table)}")
    return table


def _prefix_error(lengths, still, r) -> ValueError:
    """The error for a candidate still in the race with fewer than ``r`` seeds."""
    j = int(np.argmax(lengths))
    i = next(i for i in range(len(lengths)) if still[i] and lengths[i] < r)
    return ValueError(
        f"scores[{i}] has {lengths[i]} seeds but scores[{j}] has {lengths[j]}: candidate {i} "
        f"was not eliminated by seed {lengths[i]}, and a candidate still in the race must "
        "have at least as many seeds as any other (give every survivor each seed before "
        "the next)")


def _check_args(scores, delta, alpha, rule, n0, max_seeds, variance):
    rule = check_choice(rule, RULES, "rule")
    variance = check_choice(variance, VARIANCES, "variance")
    delta = check_number(delta, "delta", positive=True)
    alpha = check_probability(alpha, "alpha")
    n0 = check_positive_int(n0, "n0", minimum=2)
    if max_seeds is not None:
        max_seeds = check_positive_int(max_seeds, "max_seeds", minimum=1)
        if max_seeds < n0:
            raise ValueError(f"max_seeds must be >= n0={n0} (the first stage), "
                             f"got {max_seeds}")
    return _as_table(scores), delta, alpha, rule, n0, max_seeds, variance


def select(scores, delta: float, alpha: float = 0.05, *, rule: str = "sequential",
           n0: int = DEFAULT_N0, max_seeds: int | None = None,
           variance: str = "running-max") -> Selection:
    """Indifference-zone selection of the best candidate from paired seeds (module doc).

    ``scores[i]`` is candidate ``i``'s scores on the study's seeds, in seed order; higher
    is better. ``delta`` (> 0) is the smallest difference worth detecting, in score units.
    Call with the table so far: before ``n0`` seeds each it returns ``done=False`` with
    every candidate surviving; give each survivor seeds up to ``next_n`` (one at a time
    is always fine) and call again until ``done``. A table the procedure could not have
    produced raises ``ValueError``: every candidate still in the race (not eliminated at
    an earlier stage by this same replay) must have at least as many scores as any other.
    ``max_seeds`` caps the seeds per candidate: reached with several survivors, the race
    ends with ``reason="max_seeds"`` and ``chosen=None``.
    """
    table, delta, alpha, rule, n0, max_seeds, variance = _check_args(
        scores, delta, alpha, rule, n0, max_seeds, variance)
    k, lengths = len(table), np.array([t.size for t in table])
    x = np.full((1, k, max(int(lengths.max()), 1)), np.nan)
    for i, t in enumerate(table):
        x[0, i, :t.size] = t
    variance = variance if rule == "sequential" else "first-stage"  # what fixed uses
    common = {"rule": rule, "n0": n0, "delta": delta, "alpha": alpha, "variance": variance,
              "max_seeds": max_seeds, "n_seeds": tuple(int(v) for v in lengths)}
    seq = rule == "sequential"
    common["h2"] = kn_constants(k, n0, alpha)[1] if seq else None
    common["t_crit"] = None if seq else bonferroni_t(k, n0, alpha)
    if lengths.max() < n0:
        if lengths.min() < lengths.max():
            raise _prefix_error(lengths, np.ones(k, bool), int(lengths.max()))
        return _build(x[0], common, RUNNING, 0, np.zeros(k, int), np.zeros(k, bool),
                      -1, np.ones(k, bool), None, n0, None)
    if lengths.min() < n0:
        raise _prefix_error(lengths, np.ones(k, bool), n0)
    if rule == "fixed":
        return _fixed(x, lengths, common)
    res = race(x, n0, common["h2"], delta, variance, max_seeds, lengths[None])
    if res.status[0] == INVALID:
        raise _prefix_error(lengths, res.active[0], int(res.stage[0]) + 1)
    s2, active = res.s2[0], res.active[0]
    pairs = s2[np.ix_(active, active)].max() if active.sum() > 1 else 0.0
    stage = int(res.stage[0])
    max_stage = seeds_to_decide(common["h2"], pairs, delta, n0)
    max_stage = min(max_stage, max_seeds) if max_seeds else max_stage
    max_stage = stage if res.status[0] != RUNNING else max_stage
    return _build(x[0], common, int(res.status[0]), stage, res.elim[0], res.tied[0],
                  int(res.chosen[0]), active, s2, stage + 1, max_stage)


def seeds_to_decide(h2: float, s2: float, delta: float, n0: int) -> int:
    """The seeds a candidate after which every continuation region of pair variance
    ``s2`` (the largest ``S2_il`` among survivors) has closed: ``max(n0, ceil(h2 s2 /
    delta^2))`` (module doc); with no cap, what ``max_stage`` would say."""
    return max(n0, math.ceil(h2 * s2 / delta**2 - 1e-9))


def _fixed(x, lengths, common) -> Selection:
    k, n0 = x.shape[1], common["n0"]
    s2 = first_stage_variances(x[0], n0)
    n_fix = int(fixed_n(s2, k, n0, common["alpha"], common["delta"]))
    cap = common["max_seeds"]
    target = min(n_fix, cap) if cap else n_fix
    stage, none = int(lengths.min()), np.zeros(k, int)
    if stage < target:
        if stage < lengths.max():
            raise _prefix_error(lengths, np.ones(k, bool), stage + 1)
        return _build(x[0], common, RUNNING, stage, none, np.zeros(k, bool), -1,
                      np.ones(k, bool), s2, target, target)
    if target < n_fix:
        return _build(x[0], common, MAX_SEEDS, target, none, np.zeros(k, bool), -1,
                      np.ones(k, bool), s2, None, target)
    chosen, tied = fixed_outcome(x[:, :, :target], np.array([target]), s2[None],
                                 common["t_crit"], common["delta"])
    c, tied = int(chosen[0]), tied[0]
    active = np.zeros(k, bool)
    active[c] = True
    elim = np.where(active | tied, 0, target)
    return _build(x[0], common, EQUIVALENT if tied.any() else SELECTED, target, elim,
                  tied, c, active, s2, None, target)


def _build(x, common, status, stage, elim, tied, chosen, active, s2, next_n,
           max_stage) -> Selection:
    """The :class:`Selection` for one race state (``x`` is ``(k, n)``, NaN-padded)."""
    k = x.shape[0]
    n_seeds = np.array(common["n_seeds"])
    still, elim = active | tied, np.where(tied, 0, elim)
    if status != RUNNING and n_seeds[still].min() < n_seeds.max():
        raise _prefix_error(n_seeds, still, n_seeds.max())
    used = np.where(elim > 0, elim, n_seeds if stage == 0 else stage)
    means = tuple(float(np.mean(x[i, :used[i]])) if used[i] else None for i in range(k))
    ranked = [i for i in range(k) if still[i] and means[i] is not None]
    leader = max(ranked, key=lambda i: means[i]) if ranked else None
    done = status != RUNNING
    return Selection(
        done=done, reason=_REASON.get(status), chosen=None if chosen < 0 else int(chosen),
        leader=leader, survivors=tuple(int(i) for i in np.flatnonzero(still)),
        eliminated_at=tuple(int(e) if e > 0 else None for e in elim),
        used=tuple(int(u) for u in used), means=means, stage=int(stage),
        next_n=None if done else int(next_n), max_stage=max_stage,
        variances=None if s2 is None else tuple(tuple(float(v) for v in row) for row in s2),
        **common)
