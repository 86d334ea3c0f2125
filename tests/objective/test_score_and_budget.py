from __future__ import annotations

import numpy as np
import pytest

from vpopt.objective.budget import PRESETS, get_budget
from vpopt.objective.cli import parse_overrides
from vpopt.objective.result import RunResult, top_quartile_mean


def test_top_quartile_mean_known_arrays():
    assert top_quartile_mean([1, 2, 3, 4, 5, 6, 7, 8]) == pytest.approx(7.5)
    assert top_quartile_mean([-5.0]) == -5.0
    # paper layout: 2,000 values, mean of the largest 500
    r = np.arange(2000.0)
    assert top_quartile_mean(r) == pytest.approx(np.mean(np.arange(1500.0, 2000.0)))
    assert top_quartile_mean([3, 1, 2, 10, 0]) == pytest.approx(6.5)  # ceil(5/4) = 2 largest
    with pytest.raises(ValueError, match="empty"):
        top_quartile_mean([])
    with pytest.raises(ValueError, match="non-finite"):
        top_quartile_mean([1.0, np.nan])


def test_paper_budget_is_the_papers():
    paper = PRESETS["paper"]
    assert (paper.vae_epochs, paper.mdrnn_epochs, paper.generations) == (200, 60, 10_000)
    assert (paper.eval_every, paper.n_logged, paper.sigma0, paper.seq_len) == (5, 2000, 0.1, 32)
    assert (paper.lr_patience, paper.stop_patience, paper.mdrnn_lr) == (5, 30, 1e-3)


def test_overridden_budget_is_renamed_and_checked():
    assert get_budget("paper").name == "paper"
    assert get_budget("paper", generations=100).name == "paper+custom"
    assert get_budget("quick", generations=PRESETS["quick"].generations).name == "quick"
    with pytest.raises(ValueError, match="unknown Budget key 'generatoins'"):
        get_budget("quick", generatoins=3)
    with pytest.raises(ValueError, match="Budget.popsize: expected int, got 'many'"):
        get_budget("quick", popsize="many")
    with pytest.raises(ValueError, match="budget.generations must be a positive integer"):
        get_budget("quick", generations=0)
    allowed = "paper, quick, standard, decision, smoke"
    with pytest.raises(ValueError, match=f"unknown budget 'huge'; allowed: {allowed}"):
        get_budget("huge")


def test_cli_overrides_are_typed():
    from vpopt.objective.budget import Budget

    assert parse_overrides(["generations=20", "vae_lr=1e-3", "check_collapse=false"], Budget) == {
        "generations": 20, "vae_lr": 1e-3, "check_collapse": False}
    with pytest.raises(ValueError, match="key=value"):
        parse_overrides(["generations"], Budget)


@pytest.mark.slow  # needs the real smoke run (smoke_result)
def test_run_result_json_round_trip(smoke_result):
    again = RunResult.from_dict(smoke_result.to_dict())
    assert again.to_dict() == smoke_result.to_dict()
    assert {"torch", "pybullet", "cma", "numpy"} <= set(smoke_result.versions)
