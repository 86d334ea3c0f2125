"""The decided answer and the as-good-as-best set, on the synthetic landscapes' runs.

Scores are real synthetic runs (``Landscape.noisy_score``: a per-seed offset shared by
every viewpoint, so the paired test is the right one), eight seeds per viewpoint.
"""

from __future__ import annotations

import pytest

from vpopt.decision.decide import as_good_as_best, decide, statement
from vpopt.objective.synthetic import LANDSCAPES

SEEDS = list(range(500, 508))
NARROW = LANDSCAPES["narrow_peak"]  # optimum 210/45 (-2.88), broad hill 60/25 (-3.9)


def _scores(theta: float, phi: float, seeds: list[int] = SEEDS) -> list[float]:
    return [NARROW.noisy_score(theta, phi, s)[0] for s in seeds]


def _words(decision, scores, base_label):
    from vpopt import stats

    where = {k: f"θ = {k}" for k in scores}
    intervals = {k: stats.mean_interval(v).to_dict() for k, v in scores.items()}
    return statement(decision, where, intervals, len(SEEDS), f"viewpoint {base_label}")


def test_a_candidate_that_beats_the_baseline_is_the_answer():
    cands = {"peak": _scores(210.0, 45.0), "hill": _scores(62.0, 27.0)}
    base = ("paper-d", _scores(0.0, 45.0))
    decision = decide(cands, base, SEEDS)
    assert decision["verdict"] == "candidate" and decision["label"] == "peak"
    assert decision["comparison"]["a"] == "peak" and decision["p_adjusted"] < 0.05
    assert decision["n_tested"] == 2
    text = _words(decision, {**cands, "paper-d": base[1]}, "paper-d")
    assert text.startswith("θ = peak (peak) beats viewpoint paper-d by +")
    mcb = as_good_as_best({**cands, "paper-d": base[1]}, SEEDS)
    assert mcb["members"] == ["peak"] and mcb["best"] == "peak"
    assert set(mcb["excluded"]) == {"hill", "paper-d"} and mcb["level"] == 0.025


def test_the_baseline_wins_when_its_confirmed_mean_is_best():
    cands = {"floor": _scores(180.0, 75.0), "edge": _scores(300.0, 12.0)}
    base = ("paper-x", _scores(60.0, 25.0))  # the broad hill's top
    decision = decide(cands, base, SEEDS)
    assert decision["verdict"] == "baseline" and decision["label"] == "paper-x"
    text = _words(decision, {**cands, "paper-x": base[1]}, "paper-x")
    assert text.startswith("viewpoint paper-x (θ = paper-x) has the best confirmed mean")
    assert decision["significant"] and "is worse by -" in text
    assert as_good_as_best({**cands, "paper-x": base[1]}, SEEDS)["members"] == ["paper-x"]


def test_a_baseline_ahead_by_noise_says_it_is_not_distinguishable():
    cands = {"near": _scores(60.0, 25.0)}
    base = ("paper-x", _scores(61.0, 26.0))  # 1 degree away: ahead by seed noise only
    decision = decide(cands, base, SEEDS)
    assert float(sum(base[1])) > float(sum(cands["near"]))
    assert decision["verdict"] == "baseline" and not decision["significant"]
    text = _words(decision, {**cands, "paper-x": base[1]}, "paper-x")
    assert text.startswith("viewpoint paper-x (θ = paper-x) has the best confirmed mean")
    assert "It is not distinguishable from the candidates" in text
    assert f"could detect is {decision['min_detectable']:.3f}" in text


def test_a_tie_keeps_the_baseline_and_says_what_could_be_detected():
    cands = {"near": _scores(61.0, 26.0)}  # 1 degree from the baseline: no real difference
    base = ("paper-x", _scores(60.0, 25.0))
    decision = decide(cands, base, SEEDS)
    assert float(sum(cands["near"])) > float(sum(base[1]))  # the candidate looks better...
    assert decision["verdict"] == "tie" and decision["label"] == "paper-x"  # ...but is not
    assert decision["min_detectable"] > 0
    text = _words(decision, {**cands, "paper-x": base[1]}, "paper-x")
    assert "No candidate is distinguishable from viewpoint paper-x" in text
    assert "smallest difference these seeds could detect is" in text
    mcb = as_good_as_best({**cands, "paper-x": base[1]}, SEEDS)
    assert sorted(mcb["members"]) == ["near", "paper-x"] and "familywise alpha 0.05" in mcb[
        "method"]


def test_without_a_baseline_the_best_confirmed_mean_is_the_answer():
    cands = {"peak": _scores(210.0, 45.0), "hill": _scores(60.0, 25.0)}
    decision = decide(cands, None, SEEDS)
    assert decision["verdict"] == "no-baseline" and decision["label"] == "peak"
    with pytest.raises(ValueError):
        decide({}, None, SEEDS)
