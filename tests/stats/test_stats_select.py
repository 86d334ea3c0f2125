"""vpopt.stats.select: the indifference-zone race, its contract, endings and guarantee."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from vpopt.stats import Selection, select
from vpopt.stats.selection import bonferroni_t, fixed_outcome, kn_constants, race
from vpopt.stats.selection_sim import draw, simulate_selection


def lfc_table(k: int = 4, n: int = 300, seed: int = 0, lead: float = 1.0) -> np.ndarray:
    """Candidate 0 leads the others by ``lead``; per-seed effect shared; sd 1.9 noise."""
    gen = np.random.default_rng(seed)
    mu = np.where(np.arange(k) == 0, -7.0, -7.0 - lead)
    return mu[:, None] + 0.8 * gen.standard_normal(n) + 1.9 * gen.standard_normal((k, n))


def run_protocol(full: np.ndarray, delta: float = 1.0, **kw) -> list[Selection]:
    """Call select, give each survivor seeds up to next_n, repeat: every state seen."""
    table: list[list[float]] = [[] for _ in full]
    states = [select(table, delta, **kw)]
    while not states[-1].done:
        for i in states[-1].survivors:
            table[i] = list(full[i, :states[-1].next_n])
        states.append(select(table, delta, **kw))
    return states


# --- bad input: one-line ValueErrors naming the argument and the value

@pytest.mark.parametrize("delta", [0.0, -1.0, math.nan, math.inf])
def test_bad_delta(delta):
    with pytest.raises(ValueError, match=r"delta must be a positive finite number, got"):
        select([[1.0] * 10, [2.0] * 10], delta)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_bad_scores(bad):
    with pytest.raises(ValueError, match=r"scores\[1\] contains 1 NaN/infinite"):
        select([[1.0, 2.0], [1.0, bad]], 1.0)
    with pytest.raises(ValueError, match=r"scores\[0\] must be real numbers"):
        select([["a", "b"], [1.0, 2.0]], 1.0)
    with pytest.raises(ValueError, match="sequence of per-candidate"):
        select(3.0, 1.0)


def test_too_few_candidates():
    with pytest.raises(ValueError, match="at least 2 candidates, got 1"):
        select([[1.0, 2.0, 3.0]], 1.0)


def test_bad_options():
    two = [[1.0] * 3, [2.0] * 3]
    with pytest.raises(ValueError, match=r"max_seeds must be >= n0=10 .*got 5"):
        select(two, 1.0, max_seeds=5)
    with pytest.raises(ValueError, match="rule must be one of"):
        select(two, 1.0, rule="rinott")
    with pytest.raises(ValueError, match="variance must be one of"):
        select(two, 1.0, variance="pooled")
    with pytest.raises(ValueError, match="alpha"):
        select(two, 1.0, alpha=1.5)
    with pytest.raises(ValueError, match="n0 must be >= 2"):
        select(two, 1.0, n0=1)


def test_not_prefixes_of_one_seed_order():
    full = lfc_table(k=3)
    full[2] -= 30.0  # hopeless: eliminated at the first stage (10 seeds)
    assert select([list(r[:10]) for r in full], 1.0).eliminated == {2: 10}
    # the eliminated candidate has more seeds than the survivors
    with pytest.raises(ValueError, match=r"scores\[0\] has 12 seeds but scores\[2\] has 15"):
        select([list(full[0, :12]), list(full[1, :12]), list(full[2, :15])], 1.0)
    # a survivor lags another survivor
    with pytest.raises(ValueError, match=r"scores\[1\] has 11 seeds but scores\[0\] has 12"):
        select([list(full[0, :12]), list(full[1, :11]), list(full[2, :10])], 1.0)
    # before and at the first stage every candidate must have the same seeds
    with pytest.raises(ValueError, match=r"scores\[0\] has 3 seeds but scores\[1\] has 4"):
        select([list(full[0, :3]), list(full[1, :4]), list(full[2, :4])], 1.0)
    with pytest.raises(ValueError, match=r"scores\[0\] has 8 seeds but scores\[1\] has 10"):
        select([list(full[0, :8]), list(full[1, :10]), list(full[2, :10])], 1.0)
    with pytest.raises(ValueError, match=r"scores\[0\] has 11 seeds but scores\[1\] has 12"):
        select([list(full[0, :11]), list(full[1, :12]), list(full[2, :12])], 1.0,
               rule="fixed")
    # the race is over, yet the loser was given more seeds than the winner
    end = run_protocol(full)[-1]
    table = [list(full[i, :end.used[i]]) for i in range(3)]
    loser = max(end.eliminated, key=end.eliminated.get)
    table[loser] = list(full[loser, :end.stage + 2])
    with pytest.raises(ValueError, match=rf"scores\[{end.chosen}\] has {end.stage} seeds"):
        select(table, 1.0)


# --- the contract: before n0, resuming, JSON

@pytest.mark.parametrize("rule", ["sequential", "fixed"])
def test_fewer_seeds_than_first_stage(rule):
    for n in (0, 1, 9):
        s = select([list(r[:n]) for r in lfc_table()], 1.0, rule=rule)
        assert not s.done and s.chosen is None and s.reason is None
        assert s.survivors == (0, 1, 2, 3) and s.eliminated == {}
        assert s.stage == 0 and s.next_n == 10 and s.n_seeds == (n,) * 4


def test_resuming_gives_the_same_race():
    full = lfc_table(seed=3)
    states = run_protocol(full)
    last = states[-1]
    assert last.done and last.reason == "selected" and last.chosen == 0
    for before, after in zip(states, states[1:], strict=False):  # monotone elimination
        assert set(before.eliminated.items()) <= set(after.eliminated.items())
        assert after.stage >= before.stage
    # the whole table at once (everyone on all 300 seeds) replays to the same race
    at_once = select([list(r) for r in full], 1.0)
    assert at_once.eliminated_at == last.eliminated_at and at_once.chosen == last.chosen
    assert at_once.used == last.used and at_once.means == last.means
    assert at_once.n_seeds == (300,) * 4 and at_once.stage == last.stage
    # a mid-race state passed again with more seeds for the survivors only
    mid = states[len(states) // 2]
    table = [list(full[i, :mid.used[i] + (5 if i in mid.survivors else 0)])
             for i in range(4)]
    again = select(table, 1.0)
    assert set(mid.eliminated.items()) <= set(again.eliminated.items())


def test_to_dict_is_json_and_round_trips():
    s = select([list(r[:40]) for r in lfc_table()], 1.0)
    data = json.loads(json.dumps(s.to_dict(), allow_nan=False))
    assert Selection.from_dict(data) == s
    assert data["eliminated_at"] == list(s.eliminated_at)
    with pytest.raises(ValueError, match="missing key"):
        Selection.from_dict({"rule": "fixed"})


# --- the three endings

def test_selected():
    s = run_protocol(lfc_table(lead=3.0, seed=1))[-1]
    assert s.reason == "selected" and s.chosen == 0 == s.leader and s.survivors == (0,)
    assert s.next_n is None and s.max_stage == s.stage
    assert s.h2 == pytest.approx(kn_constants(4, 10, 0.05)[1]) and s.t_crit is None


def test_equivalent_sequential():
    gen = np.random.default_rng(4)
    base = -7 + 2.0 * gen.standard_normal(10)
    twin = base + 0.01 + 0.001 * gen.standard_normal(10)  # region closed at n0
    poor = base - 5.0 + 2.0 * gen.standard_normal(10)
    s = select([list(base), list(twin), list(poor)], 1.0)
    assert s.done and s.reason == "equivalent" and s.chosen == 1
    assert s.survivors == (0, 1) and s.eliminated == {2: 10}
    same = select([list(base), list(base)], 1.0)  # exact ties cannot be separated
    assert same.reason == "equivalent" and same.chosen == 0 and same.survivors == (0, 1)


def test_sign_only_removal_is_equivalent_only_within_delta():
    """A triangle closed at n0 removes the loser by sign alone; it is tied with the chosen
    only if its deficit plus the band sqrt(h2 S2 / r) is within delta, else eliminated."""
    gen = np.random.default_rng(7)
    base = -7 + 2.0 * gen.standard_normal(10)
    noise = 0.5 * gen.standard_normal(10)
    h2 = kn_constants(2, 10, 0.05)[1]
    for lead, tied in ((1.6, False), (0.1, True)):
        x = base + lead + noise - noise.mean()  # deficit exactly `lead`
        band = np.sqrt(h2 * np.var(x - base, ddof=1) / 10)
        assert h2 * np.var(x - base, ddof=1) / 1.6**2 < 10  # the triangle closes at n0
        s = select([list(base), list(x)], 1.6)
        assert s.done and s.chosen == 1 and s.stage == 10
        assert bool(lead + band <= 1.6) == tied
        if tied:
            assert s.reason == "equivalent" and s.survivors == (0, 1)
        else:
            assert s.reason == "selected" and s.eliminated == {0: 10}


def test_fixed_tie_needs_the_deficit_bound_within_delta():
    """The fixed design ties a loser with the chosen only if gap + t sqrt(S2/N) <= delta.
    A gap inside a wide noise band is not shown within delta (the old rule, gap <= band,
    tied it); a gap of 1 known to +-0.05 is, at delta 1.2."""
    n, t = 16, bonferroni_t(2, 10, 0.05)
    x = np.zeros((1, 2, n))
    x[0, 1] = 1.0  # candidate 1 leads by exactly 1
    for s2_val, tied in ((9.0, False), (0.01, True)):
        band = t * math.sqrt(s2_val / n)
        chosen, tie = fixed_outcome(x, np.array([n]), np.full((1, 2, 2), s2_val), t, 1.2)
        assert chosen[0] == 1 and bool(tie[0, 0]) == tied == (1.0 + band <= 1.2)


def test_fixed_endings():
    full = lfc_table(lead=0.0, seed=5)
    first = select([list(r[:10]) for r in full], 1.0, rule="fixed")
    n = first.next_n
    assert not first.done and n == first.max_stage > 10 and first.stage == 10
    end = select([list(r[:n]) for r in full], 1.0, rule="fixed")
    assert end.done and end.reason == "equivalent" and len(end.survivors) > 1
    assert end.chosen == max(end.survivors, key=lambda i: end.means[i])
    clear = lfc_table(lead=4.0, seed=5)
    n = select([list(r[:10]) for r in clear], 1.0, rule="fixed").next_n
    done = select([list(r[:n]) for r in clear], 1.0, rule="fixed")
    assert done.reason == "selected" and done.chosen == 0
    assert done.eliminated == {1: n, 2: n, 3: n}
    capped = select([list(r[:30]) for r in full], 1.0, rule="fixed", max_seeds=30)
    assert capped.reason == "max_seeds" and capped.chosen is None and capped.done


def test_max_seeds():
    full = lfc_table(lead=0.0, seed=6)
    s = select([list(r[:10]) for r in full], 1.0, max_seeds=10)
    assert s.done and s.reason == "max_seeds" and s.chosen is None
    assert len(s.survivors) > 1 and s.leader in s.survivors
    assert s.leader == max(s.survivors, key=lambda i: s.means[i])
    # the cap ends a race that would otherwise go on, and nothing before it changes
    free = select([list(r[:10]) for r in full], 1.0)
    assert not free.done and free.eliminated_at == s.eliminated_at


# --- the guarantee, measured through the public function

def test_guarantee_three_candidates():
    reps, delta = 300, 1.0
    tables = draw("gaussian", 3, reps, 200, delta, np.random.default_rng(7))
    chosen = [select(list(t), delta).chosen for t in tables]
    pcs = np.mean(np.array(chosen) == 0)
    assert pcs >= 0.95 - 3 * math.sqrt(0.95 * 0.05 / reps)
    # the vectorised core (what the benchmark measures) makes the same choices
    h2 = kn_constants(3, 10, 0.05)[1]
    assert list(race(tables, 10, h2, delta).chosen) == chosen


def test_good_selection_without_gap_and_fixed():
    gen = np.random.default_rng(8)
    spread = simulate_selection("spread", 4, 300, 1.0, gen)
    assert spread["ok"].mean() >= 0.95 - 3 * math.sqrt(0.95 * 0.05 / 300)
    assert spread["fixed_ok"].mean() >= 0.95 - 3 * math.sqrt(0.95 * 0.05 / 300)
    assert spread["unfinished"].sum() == 0
