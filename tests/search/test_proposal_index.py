"""``proposal_index``: a resumed study's proposals are the uninterrupted study's, none twice."""

from __future__ import annotations

import optuna
from optuna.distributions import FloatDistribution
from optuna.trial import TrialState, create_trial

from vpopt.search.sampler import proposal_index

DIST = {"theta": FloatDistribution(0, 360), "phi": FloatDistribution(10, 85)}


def _trial(number, state, params=True, failed=None):
    t = create_trial(state=state, params={"theta": 10.0 + number, "phi": 30.0} if params
                     else None, distributions=DIST if params else None,
                     values=[1.0] if state == TrialState.COMPLETE else None,
                     system_attrs={} if failed is None else {"failed_trial": failed})
    t.number = number
    return t


def test_a_retry_of_a_trial_killed_before_its_parameters_takes_its_index():
    done = [_trial(i, TrialState.COMPLETE) for i in range(3)]
    killed = _trial(3, TrialState.FAIL, params=False)
    retry = _trial(4, TrialState.RUNNING, params=False, failed=3)
    new = _trial(5, TrialState.RUNNING, params=False)
    trials = [*done, killed, retry, new]
    indices = [proposal_index(trials, t) for t in (*done, retry, new)]
    assert indices == [0, 1, 2, 3, 4]  # what the uninterrupted study drew, each once


def test_a_chain_of_retries_and_a_new_trial_between_them_stay_distinct():
    trials = [_trial(0, TrialState.COMPLETE), _trial(1, TrialState.FAIL, params=False),
              _trial(2, TrialState.FAIL, params=False, failed=1),
              _trial(3, TrialState.COMPLETE), _trial(4, TrialState.RUNNING, failed=1),
              _trial(5, TrialState.RUNNING)]
    asking = [trials[0], trials[3], trials[4], trials[5]]
    assert [proposal_index(trials, t) for t in asking] == [0, 2, 1, 3]


def test_a_retry_carrying_its_parameters_shifts_nothing():
    study = optuna.create_study()
    for i in range(3):
        study.add_trial(_trial(i, TrialState.COMPLETE))
    study.add_trial(_trial(3, TrialState.FAIL))
    study.add_trial(_trial(4, TrialState.COMPLETE, failed=3))
    trials = study.get_trials(deepcopy=False)
    fresh = _trial(5, TrialState.RUNNING, params=False)
    assert proposal_index(trials, trials[4]) == 3 and proposal_index(trials, fresh) == 4
