"""In-memory studies of a synthetic landscape: how a sampler does where the truth is known.

Used by the sampler tests and ``benchmarks/bench_search.py``; the landscapes and their
noisy scores are :mod:`vpopt.objective.synthetic`'s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from vpopt.objective.synthetic import Landscape


def simulate(landscape: Landscape, sampler: Any, n_trials: int, *,
             space: Any = None, seeds: tuple[int, ...] = (11, 12),
             checkpoints: tuple[int, ...] | None = None, warm_start: bool = False,
             evaluated_only: bool = False, recommend_seed: int = 0,
             trials_out: list[Any] | None = None) -> dict[int, Any]:
    """Run an in-memory Optuna study of ``landscape`` and recommend at ``checkpoints``.

    The trial value is the mean of ``noisy_score`` over ``seeds`` (a study's fixed seed
    list). Returns ``{n: Candidate}``: the posterior-mean recommendation
    (:func:`vpopt.search.gp.recommend`) after ``n`` complete trials, for each checkpoint
    that was reached (a grid study stops after its six points). ``trials_out``, if
    given, receives the study's trials in order.
    """
    import optuna

    from vpopt.search.gp import recommend
    from vpopt.search.space import SearchSpace, suggest_viewpoint

    space = space or SearchSpace()
    checkpoints = tuple(checkpoints or (n_trials,))
    config = _SimConfig(space)
    study = optuna.create_study(direction="maximize", sampler=sampler)
    if warm_start:
        for _, vp in space.paper_points():
            study.enqueue_trial(space.params(vp))

    def objective(trial: Any) -> float:
        vp = suggest_viewpoint(trial, config)
        return float(np.mean([landscape.noisy_score(vp.theta, vp.phi, s)[0] for s in seeds]))

    out: dict[int, Any] = {}
    done = 0
    for n in sorted(checkpoints):
        study.optimize(objective, n_trials=n - done)
        done = n
        trials = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
        pts = np.array([[t.params["theta"], t.params["phi"], space.zone().radius[0]]
                        for t in trials])
        vals = np.array([t.value for t in trials])
        out[n] = recommend(space.zone(), pts, vals, recommend_seed,
                           evaluated_only=evaluated_only)[0]
        if len(trials) < n:  # the sampler stopped the study (grid exhausted)
            break
    if trials_out is not None:
        trials_out.extend(study.get_trials(deepcopy=False))
    return out


@dataclass(frozen=True)
class _SimConfig:
    """The part of a StudyConfig that ``suggest_viewpoint`` reads."""

    search: Any
