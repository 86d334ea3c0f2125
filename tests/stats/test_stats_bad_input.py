"""Bad input is a ValueError that names the problem, never a silent NaN."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from vpopt.stats import (
    compare,
    difference_interval,
    learning_curve_bands,
    many_to_one,
    mean_interval,
    min_attainable_p,
    min_detectable_difference,
    pairwise,
    power_paired,
    power_two_sample,
    seeds_needed,
    summarize,
    to_frame,
    viewpoint_key,
)


@pytest.mark.parametrize("bad", [[1.0, np.nan, 2.0], [1.0, np.inf, 2.0]])
def test_nan_scores(bad):
    with pytest.raises(ValueError, match="NaN/infinite"):
        mean_interval(bad)
    with pytest.raises(ValueError, match="NaN/infinite"):
        compare(bad, [1.0, 2.0, 3.0])


def test_too_few_and_empty_scores():
    with pytest.raises(ValueError, match="1 run"):
        mean_interval([1.0])
    with pytest.raises(ValueError, match="empty"):
        difference_interval([], [1.0, 2.0])
    with pytest.raises(ValueError, match="1-D"):
        mean_interval([[1.0, 2.0], [3.0, 4.0]])
    with pytest.raises(ValueError, match="real numbers"):
        mean_interval(["a", "b"])


def test_unknown_method_and_bad_probabilities():
    with pytest.raises(ValueError, match="method must be one of"):
        mean_interval([1.0, 2.0], method="studentized")
    with pytest.raises(ValueError, match="test must be one of"):
        compare([1.0, 2.0], [3.0, 4.0], test="ttest")
    with pytest.raises(ValueError, match="confidence"):
        mean_interval([1.0, 2.0], confidence=95)
    with pytest.raises(ValueError, match="alpha"):
        compare([1.0, 2.0], [3.0, 4.0], alpha=0)
    with pytest.raises(ValueError, match="rng"):
        mean_interval([1.0, 2.0], "bca", rng="seed")


def test_zero_spread_in_both_samples():
    with pytest.raises(ValueError, match="zero spread"):
        compare([1.0, 1.0, 1.0], [2.0, 2.0, 2.0])


def test_paired_mismatched_seeds():
    with pytest.raises(ValueError, match="mismatched seeds"):
        compare([1.0, 2.0, 3.0], [1.5, 2.5], test="paired")
    with pytest.raises(ValueError, match=r"only in a: \[2\], only in b: \[5\]"):
        compare([1.0, 2.0, 3.0], [1.5, 2.5, 2.0], test="paired", seeds_a=[0, 1, 2],
                seeds_b=[0, 1, 5])
    with pytest.raises(ValueError, match="repeat"):
        compare([1.0, 2.0, 3.0], [1.5, 2.5, 2.0], test="paired", seeds_a=[0, 0, 2],
                seeds_b=[0, 1, 2])


def test_paired_pairwise_with_mismatched_seeds(runs):
    runs.loc[runs.index[0], "seed"] = 99
    with pytest.raises(ValueError, match="same seeds"):
        pairwise(runs, test="paired")


def test_frame_problems(runs):
    with pytest.raises(ValueError, match="empty"):
        summarize(runs.iloc[:0])
    with pytest.raises(ValueError, match=r"missing column\(s\) \['score'\]"):
        summarize(runs.drop(columns="score"))
    with pytest.raises(ValueError, match="DataFrame"):
        summarize(runs.to_dict())
    bad = runs.copy()
    bad.loc[bad.index[2], "score"] = np.nan
    with pytest.raises(ValueError, match="'score' has 1 NaN"):
        summarize(bad)
    with pytest.raises(ValueError, match="'seed' has 1 NaN"):
        summarize(runs.assign(seed=[np.nan] + runs["seed"].tolist()[1:]))
    with pytest.raises(ValueError, match="repeating a"):
        summarize(pd.concat([runs, runs.iloc[[0]]]))
    with pytest.raises(ValueError, match="mix radii"):
        summarize(runs.assign(radius=[1.0] + [1.6] * (len(runs) - 1)))


def test_viewpoint_with_one_run(runs):
    one = runs.drop(runs.index[runs.theta.eq(45) & runs.phi.eq(30)][1:])
    for fn in (summarize, pairwise):
        with pytest.raises(ValueError, match=r"theta=45 phi=30 has 1 run"):
            fn(one)
    with pytest.raises(ValueError, match=r"theta=45 phi=30 has 1 run"):
        many_to_one(one, baseline=(0, 30))


def test_many_to_one_and_pairwise_keys(runs):
    with pytest.raises(ValueError, match="baseline theta=10 phi=30 is not among"):
        many_to_one(runs, baseline=(10, 30))
    with pytest.raises(ValueError, match="no viewpoint"):
        pairwise(runs, pairs=[("theta=0 phi=30", "theta=1 phi=30")])
    with pytest.raises(ValueError, match="correction"):
        pairwise(runs, correction="sidak-ish")
    with pytest.raises(ValueError, match="besides the baseline"):
        many_to_one(runs[runs.theta.eq(0) & runs.phi.eq(30)], baseline=(0, 30))


def test_curve_problems(curves):
    with pytest.raises(ValueError, match="missing column"):
        learning_curve_bands(curves.drop(columns="generation"))
    bad = curves.copy()
    bad.loc[bad.index[0], "reward"] = np.nan
    with pytest.raises(ValueError, match="'reward' has 1 NaN"):
        learning_curve_bands(bad)
    with pytest.raises(ValueError, match="empty"):
        learning_curve_bands(curves.iloc[:0])


def test_power_inputs():
    with pytest.raises(ValueError, match="difference"):
        seeds_needed(0.0, 0.3)
    with pytest.raises(ValueError, match="sd"):
        seeds_needed(0.37, -0.3)
    with pytest.raises(ValueError, match="power"):
        seeds_needed(0.37, 0.3, power=1.0)
    with pytest.raises(ValueError, match="n must be >= 2"):
        min_detectable_difference(1, 0.3)
    with pytest.raises(ValueError, match="more than"):
        seeds_needed(1e-6, 1.0)


def test_to_frame_inputs():
    with pytest.raises(ValueError, match="empty"):
        to_frame([])
    with pytest.raises(ValueError, match="one type"):
        to_frame([mean_interval([1.0, 2.0]), compare([1.0, 2.0], [3.0, 5.0])])


# --- issue 11: every bad input listed there is a one-line ValueError naming the argument


def _one_line(exc: pytest.ExceptionInfo) -> str:
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


@pytest.mark.parametrize("bad", [[0.01, np.nan], [0.01, 1.2], [0.01, -0.1]])
def test_adjust_refuses_p_values_outside_0_1(bad):
    from vpopt.stats import adjust

    with pytest.raises(ValueError, match="p_values") as exc:
        adjust(bad)
    _one_line(exc)


@pytest.mark.parametrize(("call", "name"), [
    (lambda: power_two_sample(np.nan, 4), "effect_size"),
    (lambda: power_two_sample(0.5, np.nan), "n_a"),
    (lambda: power_two_sample(0.5, 4, np.nan), "n_b"),
    (lambda: power_paired(np.nan, 4), "effect_size"),
    (lambda: power_two_sample(0.5, 4.5), "n_a"),
    (lambda: power_two_sample(0.5, "4"), "n_a"),
    (lambda: power_paired(0.5, 3.5), "n"),
    (lambda: power_paired("0.5", 4), "effect_size"),
    (lambda: seeds_needed("a", 0.2), "difference"),
    (lambda: seeds_needed(0.3, "a"), "sd"),
    (lambda: min_attainable_p(4.5, 4), "n_a"),
    (lambda: min_attainable_p(-1, 4), "n_a"),
    (lambda: min_attainable_p(4, "4"), "n_b"),
])
def test_power_and_count_arguments(call, name):
    with pytest.raises(ValueError, match=name) as exc:
        call()
    _one_line(exc)


def test_overflowing_scores_are_refused():
    with pytest.raises(ValueError, match="scores overflows") as exc:
        mean_interval([1e308, 1e308, -1e308, 1e308])
    _one_line(exc)


@pytest.mark.parametrize("bad", [["1.0", "2.0", "3.0"], [True, False, True],
                                 np.array([True, False, True]), [1.0, "2", 3.0]])
def test_numeric_strings_and_booleans_are_not_scores(bad):
    with pytest.raises(ValueError, match="real numbers"):
        mean_interval(bad)
    with pytest.raises(ValueError, match="real numbers"):
        compare(bad, [1.0, 2.0, 3.0])


def test_frame_scores_as_strings_or_booleans(runs):
    with pytest.raises(ValueError, match="'score' holds .*string"):
        summarize(runs.assign(score=runs["score"].astype(str)))
    with pytest.raises(ValueError, match="'theta' holds booleans"):
        summarize(runs.assign(theta=True))


@pytest.mark.parametrize(("theta", "phi"), [(0, 200), (0, 0), (0, -10), (0, 90.5),
                                            ("0", 30), (True, 30), (0, np.nan)])
def test_viewpoint_key_refuses_bad_angles(theta, phi):
    with pytest.raises(ValueError, match="theta|phi") as exc:
        viewpoint_key(theta, phi)
    _one_line(exc)


def test_viewpoint_key_resolution_and_collisions(runs):
    assert viewpoint_key(350.4353, 30) == "theta=350.435 phi=30"
    assert viewpoint_key(350.43531, 30) == viewpoint_key(350.43534, 30)  # one 0.001 key...
    close = runs.copy()
    close.loc[close.theta.eq(0) & close.phi.eq(30), "theta"] = [350.43531, 350.43534] * 2
    with pytest.raises(ValueError, match="differ by less than 0.001"):  # ...never merged
        summarize(close)
    # float noise is one viewpoint, not a collision
    noisy = runs.assign(theta=runs["theta"] + 1e-12)
    assert len(summarize(noisy, method="t")) == 6


def test_pairwise_on_one_viewpoint_and_bad_baseline(runs):
    one = runs[runs.theta.eq(0) & runs.phi.eq(30)]
    with pytest.raises(ValueError, match="at least two viewpoints"):
        pairwise(one)
    with pytest.raises(ValueError, match="baseline must be a"):
        many_to_one(runs, "a")
    with pytest.raises(ValueError, match="baseline must be a"):
        many_to_one(runs, (0, 30, 1))


def test_from_dict_missing_keys():
    from vpopt.stats import Comparison, Interval

    with pytest.raises(ValueError, match=r"Interval.from_dict: data is missing key\(s\)"):
        Interval.from_dict({})
    with pytest.raises(ValueError, match="Comparison.from_dict"):
        Comparison.from_dict({"a": "x"})
    with pytest.raises(ValueError, match="needs a dict"):
        Interval.from_dict(None)


def test_bootstrap_t_needs_enough_resamples():
    with pytest.raises(ValueError, match="n_resamples=10 is too few"):
        mean_interval([1.0, 2.0, 4.0, 3.0], n_resamples=10, rng=0)
