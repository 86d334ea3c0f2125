"""The screen stage of a multi-fidelity study: the cheap rung mapped over the whole zone.

A study with a ``[fidelities]`` table (``docs/search.md``, "Multi-fidelity") evaluates its
screen rung (any :class:`~vpopt.objective.base.Objective`, ``fidelities.screen``) before
the search, at ``screen_points`` viewpoints of the zone's scrambled Sobol sequence mapped
area-uniformly (:meth:`~vpopt.search.space.Zone.qmc`, seeded by
``SeedSequence([root_seed, 2])``), each on the first ``screen_seeds`` seeds of the study's
seed list. Then the search's model uses it (:mod:`vpopt.search.prior`).

Storage and resume: every screen run is a study user attribute
``vpopt_screen:<point>:<seed>`` (``{"point", "record", "worker", "datetime"}``, the record
without its curve), stored batch by batch (``n_jobs`` runs through
:func:`vpopt.experiment.runner.run_many`, each batch stored before the next starts), so a
killed screen resumes with no finished point run again. ``reports/<name>/screen.csv``
(``SCREEN_COLUMNS``) is rewritten atomically from the storage when the stage ends,
interrupted or not; ``runs.csv`` gets the same runs as rows with ``stage = "screen"``
(after the search and confirm rows, :mod:`vpopt.study.tables`).

The rungs' versions are stored at creation (``vpopt_fidelities``) and compared on
resume: a screen or decision rung whose ``version`` changed is refused before anything
runs (:func:`check_versions`), since the stored map (or trials) would not be comparable.
"""

from __future__ import annotations

import datetime as dt
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from vpopt.experiment.files import seed_list
from vpopt.experiment.records import compute_seconds, write_csv
from vpopt.experiment.runner import run_many
from vpopt.objective.base import FunctionObjective, Objective, resolve_objective
from vpopt.scene.viewpoint import Viewpoint
from vpopt.search.prior import ScreenPrior
from vpopt.search.space import PAN, RADIUS, TILT
from vpopt.search.storage import worker_info
from vpopt.study.config import StudyConfig
from vpopt.study.tables import SCREEN_PREFIX, iter_runs, screen_key
from vpopt.study.trials import StudyError

if TYPE_CHECKING:
    import optuna

FIDELITIES_ATTR = "vpopt_fidelities"
SCREEN_COLUMNS = ["point", "theta", "phi", "radius", "seed", "score", "compute_s", "cached",
                  "objective"]


def screen_rung(config: StudyConfig) -> Objective:
    """The screen rung, an ``Objective`` instance; ``ValueError`` naming ``fidelities.screen``.

    A plain function (wrapped as ``FunctionObjective``, version ``"unversioned"``) is
    refused: a screen map is reused across resumes only while its rung's version holds.
    """
    ref = config.fidelities.screen
    try:
        rung = resolve_objective(ref)
    except ValueError as exc:
        raise ValueError(f"fidelities.screen: {exc}") from None
    if isinstance(rung, FunctionObjective):
        raise ValueError(
            f"fidelities.screen {ref!r} is a plain function, not an Objective instance "
            "(vpopt.objective.base.Objective): a screen rung needs a version that the "
            "study checks when it resumes")
    return rung


def rung_versions(config: StudyConfig) -> dict[str, dict[str, str]]:
    """``{"screen": {objective, version}, "decision": {...}}`` as this file resolves them."""
    return {"screen": {"objective": config.fidelities.screen,
                       "version": str(screen_rung(config).version)},
            "decision": {"objective": config.objective,
                         "version": str(config.run_spec().resolve().version)}}


def check_versions(study: optuna.Study, config: StudyConfig) -> None:
    """Store the rungs' versions in a new study; refuse a changed one on resume."""
    if not config.fidelities.enabled:
        return
    want, have = rung_versions(config), study.user_attrs.get(FIDELITIES_ATTR)
    if have is None:
        study.set_user_attr(FIDELITIES_ATTR, want)
        return
    for rung, what in (("screen", "screen map"), ("decision", "trials")):
        old, new = have.get(rung, {}), want[rung]
        if old != new:
            raise ValueError(
                f"fidelities.{rung}: study {config.name!r} was made with {rung} rung "
                f"{old.get('objective')!r} version {old.get('version')!r}, this file's is "
                f"{new['objective']!r} version {new['version']!r}; its stored {what} would "
                "not be comparable. Use another study name, or restore that version")


def screen_seed(config: StudyConfig) -> int:
    """The Sobol seed of the screen's points, ``SeedSequence([root_seed, 2])``."""
    return int(np.random.SeedSequence([config.root_seed, 2]).generate_state(1)[0])


def screen_points(config: StudyConfig) -> np.ndarray:
    """The ``(screen_points, 3)`` trial-coordinate points the screen maps."""
    return config.search.zone().qmc(config.fidelities.screen_points, screen_seed(config))


@dataclass
class ScreenTable:
    """The screen's runs: ``records[(point, seed)]`` over ``points`` x ``seeds``."""

    points: np.ndarray
    seeds: list[int]
    records: dict[tuple[int, int], dict[str, Any]] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        return len(self.records) == len(self.points) * len(self.seeds)

    def scores(self) -> np.ndarray:
        """Each point's mean score over the screen seeds (NaN where none is done)."""
        out = np.full(len(self.points), np.nan)
        for i in range(len(self.points)):
            got = [self.records[(i, s)]["score"] for s in self.seeds if (i, s) in self.records]
            out[i] = float(np.mean(got)) if got else np.nan
        return out

    def seconds(self) -> float:
        """Compute seconds of every screen run (the objective's ``timings.total``)."""
        return float(sum(compute_seconds(r) for r in self.records.values()))

    def frame(self) -> pd.DataFrame:
        """``screen.csv``: one row per run, ``SCREEN_COLUMNS``, by point then seed."""
        rows = []
        for (i, s), rec in sorted(self.records.items()):
            vp = rec["viewpoint"]
            rows.append({"point": i, "theta": vp["theta"], "phi": vp["phi"],
                         "radius": vp["radius"], "seed": s, "score": rec["score"],
                         "compute_s": compute_seconds(rec), "cached": bool(rec.get("cached")),
                         "objective": rec.get("objective", "")})
        return pd.DataFrame(rows, columns=SCREEN_COLUMNS)


def load_table(study: optuna.Study, config: StudyConfig) -> ScreenTable:
    """The screen runs stored in ``study`` for ``config``'s points and seeds."""
    points = screen_points(config)
    table = ScreenTable(points, seed_list(config.root_seed, config.fidelities.screen_seeds))
    wanted = set(table.seeds)
    for key, item in study.user_attrs.items():
        if not key.startswith(SCREEN_PREFIX):
            continue
        point, seed = int(item["point"]), int(item["record"]["seed"])
        if seed in wanted and 0 <= point < len(points):
            table.records[(point, seed)] = item["record"]
    return table


def _viewpoint(config: StudyConfig, point: np.ndarray) -> Viewpoint:
    return config.search.viewpoint({PAN: point[0], TILT: point[1], RADIUS: point[2]})


def _store(study: optuna.Study, chunk: list[tuple[int, int]], records: list[dict[str, Any]],
           table: ScreenTable) -> None:
    now = dt.datetime.now(dt.UTC).isoformat()
    for (i, s), rec in zip(chunk, records, strict=True):
        slim = {k: v for k, v in rec.items() if k != "curve"}
        study.set_user_attr(screen_key(i, s), {"point": i, "record": slim,
                                               "worker": worker_info(), "datetime": now})
        table.records[(i, s)] = slim


def run_screen(study: optuna.Study, config: StudyConfig, *, progress: bool = True
               ) -> ScreenTable:
    """Evaluate the screen rung wherever the storage lacks a run; the complete table.

    Batches of ``n_jobs`` runs, each stored before the next starts; a bar with ETA over
    the runs still to do; ``screen.csv`` rewritten on the way out (also on Ctrl-C).
    """
    table = load_table(study, config)
    todo = [(i, s) for i in range(len(table.points)) for s in table.seeds
            if (i, s) not in table.records]
    spec = config.run_spec().replace(objective=config.fidelities.screen)
    batch = max(1, config.n_jobs if config.n_jobs > 0 else os.cpu_count() or 1)
    total = len(table.points) * len(table.seeds)
    bar = tqdm(total=total, initial=total - len(todo), desc=f"screen {config.name}",
               unit="view", file=sys.stderr, disable=not progress or not todo,
               dynamic_ncols=True)
    try:
        for start in range(0, len(todo), batch):
            chunk = todo[start:start + batch]
            tasks = [(_viewpoint(config, table.points[i]), s) for i, s in chunk]
            try:
                records = run_many(spec, tasks, config.n_jobs)
            except Exception as exc:
                raise StudyError(f"screen rung {config.fidelities.screen!r} failed (batch "
                                 f"of {len(chunk)} from point {chunk[0][0]}): "
                                 f"{type(exc).__name__}: {exc}") from exc
            _store(study, chunk, records, table)
            bar.update(len(chunk))
    finally:
        bar.close()
        write_screen_csv(config.report_dir, table)
    return table


def write_screen_csv(report_dir: Path, table: ScreenTable) -> Path:
    """``report_dir/screen.csv`` from ``table``, written atomically."""
    return write_csv(table.frame(), Path(report_dir) / "screen.csv")


def build_prior(config: StudyConfig, table: ScreenTable) -> ScreenPrior:
    """The search's prior from a complete table: the surface's length scale fixed at the
    sampler's ``explore_lengthscale`` (:class:`~vpopt.search.prior.ScreenSurface`)."""
    if not table.complete:
        raise ValueError(f"study {config.name!r}: the screen map is incomplete "
                         f"({len(table.records)} of {len(table.points) * len(table.seeds)})")
    return ScreenPrior.from_table(config.search.zone(), table.points, table.scores(),
                                  random_state=config.sampler_seed(),
                                  lengthscale_deg=config.sampler.explore_lengthscale)


def fidelity_record(study: optuna.Study, config: StudyConfig, table: ScreenTable,
                    prior: ScreenPrior, points: np.ndarray, values: np.ndarray,
                    trials: list[Any]) -> dict[str, Any]:
    """``best.json``'s ``fidelities``: which rung produced which number, with its cost.

    ``prior`` is refitted on the complete trials exactly as the recommendation fits it
    (``random_state = sampler_seed``), so ``a``, ``b`` are the recommendation's.
    """
    versions, rung = rung_versions(config), screen_rung(config)
    trial_runs = [r for t in trials for r in t.user_attrs.get("runs", [])]
    confirm_records = [item["record"] for item in iter_runs(study)
                       if item["stage"] == "confirm"]
    model = prior.model(config.search.zone(), random_state=config.sampler_seed())
    fitted = model.fit(points, values).record() if len(values) >= 3 else None
    return {
        "use": config.fidelities.use,
        "screen": {**versions["screen"], "fidelity": getattr(rung, "fidelity", ""),
                   "expected_cost_s": getattr(rung, "expected_cost_s", None),
                   "points": len(table.points), "seeds": table.seeds,
                   "runs": len(table.records), "seconds": table.seconds(),
                   "table": "screen.csv", "surface": prior.surface.record(),
                   "produced": "screen.csv and the runs.csv rows with stage = screen; "
                               "s(x), the search model's prior mean"},
        "decision": {**versions["decision"], "budget": config.budget.name,
                     "fidelity": getattr(config.run_spec().resolve(), "fidelity", ""),
                     "trials": len(values), "seeds_per_trial": config.seeds_per_trial,
                     "runs": len(trial_runs), "confirm_runs": len(confirm_records),
                     "seconds": float(sum(compute_seconds(r) for r in trial_runs)),
                     "confirm_seconds": float(sum(compute_seconds(r)
                                                  for r in confirm_records)),
                     "produced": "every trial value, the runs.csv rows with stage search "
                                 "and confirm, the confirm statistics and the answer"},
        "prior": fitted,
        "posterior_mean": "candidates' and the baseline's posterior_mean are the "
                          "decision-rung model's, a + b s(x) + the GP of the residuals",
    }
