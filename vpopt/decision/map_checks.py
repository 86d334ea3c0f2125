"""The worse-region map's checks of the screen: decision-rung runs where the screen is lowest.

A multi-fidelity study's model reads ``y = a + b s(x) + g(x)`` (:mod:`vpopt.search.prior`),
``b`` fitted on the trials. The search spends the decision rung where the screen is high,
near the optimum, so its trials span little of the screen's range, and where the screen
is low nothing measures how far down the decision rung goes. There the map
(:mod:`vpopt.decision.worse_region`, whose difference sd carries ``b``'s standard error)
can be sure of nothing and flags nothing. Measured on ``reports/occluded-mf`` (10 trials):
the trials' screen values span -0.128 to -0.101 m of the screen's -0.54 to -0.10 m; their
correlation with the trial values is -0.59, driven by one steep view that sees every
target and scores like an image-blind agent. So ``b`` is clamped to 0, with a standard
error of 103, and the map covers none of the region where the wall hides the targets.

So after the decision, a study with a screen runs ``fidelities.map_checks`` views at the
decision rung, on the trials' seeds (``seeds_per_trial``). The views are chosen from the
screen's points, lowest smoothed screen value ``s(x)`` first, each at least
``sampler.explore_lengthscale`` degrees of arc from every trial and every earlier check.
A straight line's slope is measured best at the ends of the range (the most leverage), and
the trials already hold the top end. If the screen's low region is a false alarm, the
checks score like the trials, ``b`` stays small, and the map flags nothing there; that is
the right answer too. The checks run after the race and do not feed the recommendation,
so the decision cannot depend on them.

Storage and resume: each run is a study user attribute ``vpopt_check:<theta>:<phi>:
<radius>:<seed>`` (``{"check", "record", "worker", "datetime"}``), stored batch by batch
(``n_jobs`` runs), so a killed stage resumes with no finished run run again. They are
``runs.csv`` rows with ``stage = "check"`` (:mod:`vpopt.study.tables`), and
``best.json``'s ``worse_region.checks`` lists them.
"""

from __future__ import annotations

import datetime as dt
import os
import sys
from typing import TYPE_CHECKING, Any

import numpy as np
from tqdm import tqdm

from vpopt.decision import race
from vpopt.decision.config import StudySettings
from vpopt.decision.worse_region import worse_region_record
from vpopt.experiment.runner import run_many
from vpopt.scene.viewpoint import Viewpoint
from vpopt.search.space import spread
from vpopt.search.storage import worker_info

if TYPE_CHECKING:
    import optuna

    from vpopt.search.prior import ScreenPrior

CHECK_PREFIX = "vpopt_check:"

def check_key(vp: Viewpoint, seed: int) -> str:
    """The study user-attribute key of a map check's run."""
    return f"{CHECK_PREFIX}{vp.theta:.6f}:{vp.phi:.6f}:{vp.radius:.6f}:{int(seed)}"


def check_points(screen: np.ndarray, prior: ScreenPrior, trials: np.ndarray, n: int,
                 separation_deg: float) -> np.ndarray:
    """The ``(n, 3)`` views to check (module doc): the screen's points by ascending
    ``s(x)``, each ``separation_deg`` from the trials and the points already taken. Fewer
    than ``n`` if the zone holds no more such points."""
    points = np.asarray(screen, dtype=float)
    order = np.argsort(prior.surface(points), kind="stable")
    return points[spread(points, order, n, separation_deg, taken=trials)].reshape(-1, 3)


def _viewpoint(p: np.ndarray) -> Viewpoint:
    return Viewpoint(round(float(p[0]), 6), round(float(p[1]), 6), round(float(p[2]), 6))


def run_checks(study: optuna.Study, config: StudySettings, screen: np.ndarray,
               prior: ScreenPrior, trials: np.ndarray, seeds: list[int], *,
               progress: bool = False) -> list[dict[str, Any]]:
    """Run the checks the storage lacks; each check as ``{"point", "viewpoint", "seeds",
    "scores", "screen"}`` in choice order (the map's extra points). ``screen``: the
    screen's points (trial coordinates, ``(n, 3)``)."""
    points = check_points(screen, prior, trials, config.fidelities.map_checks,
                          config.sampler.explore_lengthscale)
    views = [_viewpoint(p) for p in points]
    attrs = study.user_attrs
    known = {(i, s): attrs[check_key(vp, s)]["record"] for i, vp in enumerate(views)
             for s in seeds if check_key(vp, s) in attrs}
    todo = [(i, s) for i in range(len(views)) for s in seeds if (i, s) not in known]
    batch = max(1, config.n_jobs if config.n_jobs > 0 else os.cpu_count() or 1)
    bar = tqdm(total=len(todo), desc=f"map checks {config.name}", unit="run",
               file=sys.stderr, disable=not progress or not todo, dynamic_ncols=True)
    with bar:
        for start in range(0, len(todo), batch):
            chunk = todo[start:start + batch]
            records = run_many(config.run_spec(), [(views[i], s) for i, s in chunk],
                               config.n_jobs)
            now = dt.datetime.now(dt.UTC).isoformat()
            for (i, s), rec in zip(chunk, records, strict=True):
                study.set_user_attr(check_key(views[i], s), {
                    "check": i, "record": rec, "worker": worker_info(), "datetime": now})
                known[(i, s)] = rec
            bar.update(len(chunk))
    surface = prior.surface(points) if len(points) else np.zeros(0)
    return [{"point": [float(v) for v in points[i]], "viewpoint": vp.to_dict(),
             "seeds": list(seeds), "scores": [float(known[(i, s)]["score"]) for s in seeds],
             "screen": float(surface[i])} for i, vp in enumerate(views)]


def map_stage(study: optuna.Study, config: StudySettings, report: dict[str, Any],
              fitted: tuple[np.ndarray, np.ndarray, list], screen: np.ndarray | None,
              prior: ScreenPrior | None, seeds: list[int], *, progress: bool = False
              ) -> None:
    """The end of :func:`vpopt.decision.confirm.conclude`: ``best.json``'s ``worse_region``.

    Where the GP, with each trial's noise measured from its seeds, is 95% sure f is more
    than δ below the recommendation (the select rule's δ, or the same default from the
    runs' references). A multi-fidelity study first runs its checks (module doc), only
    when a map can be drawn at all: a recommendation, a δ and two or more seeds a trial.
    ``fitted``: the complete trials' points, values and trials; ``seeds``: the trials';
    ``screen``: a multi-fidelity study's screen points (``ScreenTable.points``), or None.
    """
    points, values, trials = fitted
    if len(values) < 3 or report["recommendation"] is None:
        return
    records = [r for t in trials for r in t.user_attrs.get("runs", [])]
    try:
        delta = (report["selection"]["delta"] if "selection" in report
                 else race.resolve_delta(config, records)["delta"])
    except ValueError as exc:
        report["worse_region_note"] = f"no worse-region map: {exc}"
        return
    checks = None
    if (screen is not None and prior is not None and config.fidelities.map_checks > 0
            and config.seeds_per_trial >= 2):
        checks = run_checks(study, config, screen, prior, points, seeds, progress=progress)
    map_record(config, report, fitted, delta, prior, checks)


def map_record(config: StudySettings, report: dict[str, Any],
               fitted: tuple[np.ndarray, np.ndarray, list], delta: float,
               prior: ScreenPrior | None = None, checks: list[dict[str, Any]] | None = None
               ) -> None:
    """The map on the trials and ``checks`` (each a point of its own in the fit, numbered
    -1, -2, ... there, and listed apart in the record)."""
    points, values, trials = fitted
    seed_scores = [[r["score"] for r in t.user_attrs.get("runs", [])] for t in trials]
    numbers = [t.number for t in trials]
    checks = checks or []
    if checks:
        points = np.vstack([points, [c["point"] for c in checks]])
        values = np.append(values, [float(np.mean(c["scores"])) for c in checks])
        seed_scores += [c["scores"] for c in checks]
        numbers += [-1 - k for k in range(len(checks))]
    vp = report["recommendation"]["viewpoint"]
    try:
        report["worse_region"] = worse_region_record(
            config.search.zone(), points, values, [vp["theta"], vp["phi"], vp["radius"]],
            delta, config.sampler_seed(), seed_scores=seed_scores, trial_numbers=numbers,
            prior=prior)
        if checks:
            _list_checks(report["worse_region"], checks)
    except ValueError as exc:  # e.g. one seed per trial: the noise cannot be measured
        report["worse_region_note"] = (
            f"no worse-region map: {exc}; the map needs each trial's noise measured from "
            "two or more seeds (the GP's learned noise was measured overconfident, "
            "docs/search.md, 'The worse region')")


def _list_checks(record: dict[str, Any], checks: list[dict[str, Any]]) -> None:
    """Move the checks out of the record's trial counts into ``checks`` (each flagged or
    not, by the same rule as the map's cells)."""
    inside = {-e["number"] - 1: e for e in record["trials_inside"] if e["number"] < 0}
    record["trials_inside"] = [e for e in record["trials_inside"] if e["number"] >= 0]
    record["n_trials"] -= len(checks)
    record["checks"] = [
        {"label": f"check-{k + 1}", "viewpoint": c["viewpoint"], "seeds": c["seeds"],
         "scores": c["scores"], "mean": float(np.mean(c["scores"])), "screen": c["screen"],
         "worse": k in inside, "probability": inside[k]["probability"] if k in inside
         else None} for k, c in enumerate(checks)]
    record["checks_rule"] = (
        "fidelities.map_checks views at the decision rung after the decision, lowest "
        "screen first, each sampler.explore_lengthscale from the trials and each other; "
        "fitted with the trials, not used by the recommendation (vpopt.decision.map_checks)")
