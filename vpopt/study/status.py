"""``vpopt status STUDY.toml``: where a study stands, read from its storage, changing nothing.

A study that is running, paused or killed keeps everything in its storage; this command
reads it and prints, in order: the trials by state, the screen's progress (a
multi-fidelity study), the compute spent by stage (``compute_s``, as ``runs.csv`` counts
it), the confirm stage and, for ``rule = "select"``, where the race stands: each
contestant's seeds, mean and sd, who is still in, the seeds the next stage needs and the
most the race can take with the variances seen so far (``Selection.max_stage``). Then the
decision, if ``best.json`` holds one.

It never writes: SQLite is opened read-only (``mode=ro``) and without the study's lock, so
it can run beside the ``vpopt study`` that holds the lock (WAL lets a reader in). The race
state is recomputed with the same :func:`vpopt.stats.select` the race calls, on the same
table (each contestant's longest prefix of the seed list, cut to the seeds every
contestant has), so it is what the race would decide if it resumed now. The contestants
are the labels of the stored confirm runs, the baseline (``paper-*``) last, as the race
orders them; before the first confirm run is stored there is no race to show.
"""

from __future__ import annotations

import argparse
import json
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any

from vpopt.study.config import load_study


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("study_file", help="the study's TOML file (see studies/demo.toml)")
    parser.add_argument("--storage", help="Optuna storage URL (default: the study file's, "
                        "sqlite:///reports/<study>/study.db)")
    parser.add_argument("--name", help="study name (default: the file's name or stem)")


def read_only_url(url: str) -> str:
    """``url``, for SQLite as a read-only URI (a missing file is an error, not a new
    database); server URLs unchanged. ``ValueError`` if the SQLite file does not exist."""
    from vpopt.search.storage import sqlite_path

    db = sqlite_path(url)
    if db is None:
        return url
    if not db.is_file():
        raise ValueError(f"no study storage at {db} (the study has not been started, or "
                         "--storage names another database)")
    return f"sqlite:///file:{db.resolve()}?mode=ro&uri=true"


def _load(config: Any, url: str) -> Any:
    import optuna

    from vpopt.search.storage import mask_url

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        return optuna.load_study(study_name=config.name, storage=read_only_url(url))
    except KeyError:
        raise ValueError(f"storage {mask_url(url)} holds no study named {config.name!r}"
                         ) from None


def target_trials(study: Any, config: Any) -> int:
    """The COMPLETE trials the study aims for: what the latest ``vpopt study`` stored
    (its ``--n-trials``, else the file's), or the file's for a study that stored none."""
    from vpopt.study.tables import TARGET_ATTR

    return int(study.user_attrs.get(TARGET_ATTR, config.n_trials))


def trial_lines(study: Any, config: Any) -> list[str]:
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    count = {s: sum(t.state == s for t in trials) for s in TrialState}
    target = target_trials(study, config)
    line = (f"trials: {count[TrialState.COMPLETE]}/{target} complete, "
            f"{count[TrialState.RUNNING]} running, {count[TrialState.FAIL]} failed")
    if count[TrialState.WAITING]:
        line += f", {count[TrialState.WAITING]} queued"
    if target != config.n_trials:
        line += f" (the latest vpopt study asked for {target}; the file says {config.n_trials})"
    done = [t for t in trials if t.state == TrialState.COMPLETE]
    left = target - len(done)
    if left > 0:
        line += _search_left(left, [r for t in done for r in t.user_attrs.get("runs", [])],
                             config)
    out = [line]
    if done:
        best = max(done, key=lambda t: t.value)
        vp = best.user_attrs.get("viewpoint") or {}
        out.append(f"  luckiest trial: #{best.number} theta={vp.get('theta', 0):.1f} "
                   f"phi={vp.get('phi', 0):.1f}: {best.value:.3f} over "
                   f"{len(best.user_attrs.get('runs', []))} seeds (not the answer)")
    return out


def _search_left(trials: int, records: list[Any], config: Any) -> str:
    """``"; about N h left"`` for ``trials`` more trials: their runs, ``n_jobs`` at a time
    (one trial's seeds share the processes), at the median finished run's ``compute_s``."""
    import math

    from vpopt.experiment.records import compute_seconds

    if not records:
        return ""
    from vpopt.decision.confirm import _batch_size

    per_trial = math.ceil(config.seeds_per_trial / _batch_size(config))
    hours = trials * per_trial * statistics.median(map(compute_seconds, records)) / 3600
    return f"; {trials} to go, about {hours:.1f} h at the median run's time"


def compute_lines(study: Any) -> list[str]:
    """Runs and compute seconds by stage, as ``runs.csv``'s ``compute_s`` sums them."""
    from vpopt.experiment.records import compute_seconds
    from vpopt.study.tables import iter_runs

    runs: dict[str, list[float]] = defaultdict(list)
    for item in iter_runs(study, screen=True):
        runs[item["stage"]].append(compute_seconds(item["record"]))
    if not runs:
        return ["compute: no run stored yet"]
    parts = [f"{stage} {len(s)} runs {sum(s):,.0f} s" for stage, s in runs.items()]
    total = sum(sum(s) for s in runs.values())
    return [f"compute (compute_s): {'; '.join(parts)}; total {total:,.0f} s "
            f"({total / 3600:.2f} h)"]


def screen_lines(study: Any, config: Any) -> list[str]:
    if not config.fidelities.enabled:
        return []
    from vpopt.study.screen import load_table

    table = load_table(study, config)
    want = len(table.points) * len(table.seeds)
    return [f"screen ({config.fidelities.screen}): {len(table.records)}/{want} runs"
            + ("" if table.complete else "; the study resumes it")]


def contestants(study: Any, seeds: list[int]
                ) -> tuple[list[tuple[str, Any]], list[list[float]], list[Any]]:
    """The race's contestants from the stored confirm runs: ``(label, viewpoint)``
    (baseline last), each one's score prefix on ``seeds`` over every stored run (search
    runs included, as the race reuses them), and every stored record."""
    from vpopt.decision.confirm import _known_runs
    from vpopt.decision.race import _prefix
    from vpopt.scene.viewpoint import Viewpoint
    from vpopt.study.tables import iter_runs

    known = _known_runs(study)  # the race's own lookup, search runs included
    where: dict[str, Any] = {}
    for item in iter_runs(study):
        if item["stage"] == "confirm" and item["candidate"]:
            where.setdefault(item["candidate"], Viewpoint(**item["record"]["viewpoint"]))
    labels = sorted(where, key=lambda s: (s.startswith("paper-"), s))
    table = [_prefix(known, where[label], seeds) for label in labels]
    return [(label, where[label]) for label in labels], table, list(known.values())


def race_lines(study: Any, config: Any) -> list[str]:
    """The select race as it stands (see the module docstring)."""
    from vpopt import stats
    from vpopt.decision.race import resolve_delta
    from vpopt.study.tables import SEEDS_ATTR

    cfg = config.confirm
    seeds = list(study.user_attrs.get(SEEDS_ATTR) or config.seed_list())[:cfg.max_seeds]
    labels, table, records = contestants(study, seeds)
    if not labels:
        return ["confirm (select): not started (no confirm run stored)"]
    if len(labels) < 2:  # the first stage runs contestant by contestant
        return [f"confirm (select): the first stage is under way: {labels[0][0]} has "
                f"{len(table[0])} of {cfg.first_stage} seeds; the other contestants follow"]
    delta = resolve_delta(config, records)["delta"]
    try:  # select replays the prefix: seeds run ahead of the race are ignored
        sel = stats.select(table, delta, cfg.alpha, n0=cfg.first_stage,
                           max_seeds=cfg.max_seeds)
    except ValueError:  # a contestant behind the others: the race starts from the common
        common = min(len(t) for t in table)
        table = [t[:common] for t in table]
        sel = stats.select(table, delta, cfg.alpha, n0=cfg.first_stage,
                           max_seeds=cfg.max_seeds)
    table = [t[:n] for t, n in zip(table, sel.used, strict=True)]
    out = [f"confirm (select, δ = {delta:.3g}, alpha = {cfg.alpha:g}, max_seeds "
           f"{cfg.max_seeds})"]
    for i, (label, vp) in enumerate(labels):
        sd = statistics.stdev(table[i]) if len(table[i]) > 1 else float("nan")
        fate = ("in" if i in sel.survivors
                else f"eliminated after {sel.eliminated_at[i]} seeds")
        out.append(f"  {label} (theta={vp.theta:.1f} phi={vp.phi:.1f}): {len(table[i])} "
                   f"seeds, mean {statistics.fmean(table[i]):.3f} (sd {sd:.2f}), {fate}")
    if sel.done:
        out.append(f"  the race is decided ({sel.reason})")
    else:
        more = sum(max(0, sel.next_n - len(table[i])) for i in sel.survivors)
        out.append(f"  undecided: the next stage needs {sel.next_n} seeds each ({more} more "
                   f"runs){_at_most(sel, table, records, config)}")
    return out


def _at_most(sel: Any, table: list[list[float]], records: list[Any], config: Any) -> str:
    """The race's end with the variances seen so far, in seeds, runs and wall time (the
    median run's ``compute_s``, ``n_jobs`` runs at a time)."""
    import math

    from vpopt.experiment.records import compute_seconds

    if sel.max_stage is None:
        return ""
    last = min(sel.max_stage, config.confirm.max_seeds)
    runs = sum(max(0, last - len(table[i])) for i in sel.survivors)
    text = f"; with the variances seen so far it ends by {last} seeds each at the latest"
    seconds = sorted(compute_seconds(r) for r in records)
    if not runs or not seconds:
        return text
    from vpopt.decision.confirm import _batch_size

    hours = math.ceil(runs / _batch_size(config)) * statistics.median(seconds) / 3600
    return text + f" ({runs} more runs, about {hours:.1f} h at the median run's time)"


def decision_lines(config: Any) -> list[str]:
    path = Path(config.report_dir) / "best.json"
    if not path.is_file():
        return ["decision: none yet (no best.json)"]
    rec = (json.loads(path.read_text()).get("recommendation") or {})
    return [f"decision ({rec.get('verdict')}, {path}): {rec.get('statement')}"]


def run(args: argparse.Namespace) -> int:
    config = load_study(args.study_file, {"storage": args.storage, "name": args.name})
    from vpopt.search.storage import mask_url

    study = _load(config, config.storage_url)
    lines = [f"study {config.name} in {mask_url(config.storage_url)}"]
    lines += trial_lines(study, config) + screen_lines(study, config)
    lines += compute_lines(study)
    if config.confirm.n_candidates > 0 and config.confirm.rule == "select":
        lines += race_lines(study, config)
    lines += decision_lines(config)
    print("\n".join(lines))
    return 0
