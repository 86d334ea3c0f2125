"""The three parts of ``bench_scale.py``: measured studies, the replay, the regret runs."""

from __future__ import annotations

import json
import os
import tomllib
import warnings
from pathlib import Path
from typing import Any

import joblib
import numpy as np
import pandas as pd

from vpopt.objective.synthetic import LANDSCAPES

SYNTHETIC = {"objective": "vpopt.objective.synthetic:burning_wrapped_peak",
             "budget": {"preset": "smoke"}, "sampler": {"n_startup_trials": 4,
                                                        "n_candidates": 512}}
SLEEPING = {**SYNTHETIC, "objective": "vpopt.objective.synthetic:sleepy_wrapped_peak"}
SMOKE = {"objective": "vpopt.objective:evaluate", "budget": {"preset": "smoke"},
         "search": {"radius": 1.8}}


def _study_file(folder: Path, name: str, base: dict[str, Any], trials: int) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    lines = [f'name = "{name}"', f'objective = "{base["objective"]}"', f"n_trials = {trials}",
             "seeds_per_trial = 1", "warm_start = false", "root_seed = 3",
             f'runs_dir = "{folder / "runs"}"', f'reports_dir = "{folder / "reports"}"',
             "[confirm]", "n_candidates = 0"]
    for table in ("budget", "sampler", "search"):
        if table in base:
            lines.append(f"[{table}]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in base[table].items()]
    path = folder / "study.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _search_stage(result: Any, name: str) -> tuple[float, list[float]]:
    """(wall s from the first trial's start to the last one's end, busy per process)."""
    import optuna

    storage = optuna.storages.RDBStorage(f"sqlite:///{result.report_dir / 'study.db'}")
    trials = optuna.load_study(study_name=name, storage=storage).get_trials()
    storage.engine.dispose()
    start = min(t.datetime_start for t in trials)
    wall = (max(t.datetime_complete for t in trials) - start).total_seconds()
    per_pid: dict[int, float] = {}
    for t in trials:
        for r in t.user_attrs["runs"]:
            per_pid[r["pid"]] = per_pid.get(r["pid"], 0.0) + r["wall_s"]
    return wall, sorted((v / wall for v in per_pid.values()), reverse=True)


def _one(folder: Path, label: str, base: dict[str, Any], trials: int, backend: str,
         processes: int, address: str | None) -> dict[str, Any]:
    from vpopt.study.config import load_study
    from vpopt.study.run import run_study

    name = f"{label}-{backend}-{processes}"
    flags = {"n_jobs": processes} | ({"scheduler": address} if address else {})
    config = load_study(_study_file(folder / name, name, base, trials), flags)
    result = run_study(config, progress=False)
    wall, busy = _search_stage(result, name)
    return {"study": label, "backend": backend, "processes": processes, "wall_s": wall,
            "busy": busy}


def _import_objective() -> int:
    import vpopt.objective.pipeline  # noqa: F401 - torch, pybullet: what a run imports

    return os.getpid()


def _warm_loky(processes: int) -> None:
    """Start the loky workers before a timing (a real study's pool lives for hours), with
    the objective's imports: loky takes a worker's memory after its first task as the
    baseline, and torch imported later would look like a leak and restart the worker."""
    from joblib.externals.loky import get_reusable_executor

    get_reusable_executor().shutdown(wait=True)
    if processes > 1:  # the runner's own configuration, so the pool is reused
        with joblib.parallel_config(backend="loky", inner_max_num_threads=1):
            joblib.Parallel(n_jobs=processes)(joblib.delayed(_import_objective)()
                                              for _ in range(processes))


def measured_rows(tmp: Path, trials: int, burn: float, smoke_trials: int,
                  sleep: float = 0.0) -> list[dict[str, Any]]:
    """loky 1 and 2, Dask 1 and 2 workers, side by side, on each study (``sleep`` > 0:
    also a study whose runs sleep, which no other load on the machine slows down)."""
    import distributed

    os.environ["VPOPT_SYNTHETIC_BURN"] = str(burn)  # before any worker starts
    os.environ["VPOPT_SYNTHETIC_SLEEP"] = str(sleep)
    studies = [("synthetic", SYNTHETIC, trials)] if burn > 0 else []
    if sleep > 0:
        studies.append(("sleeping", SLEEPING, trials))
    if smoke_trials:
        studies.append(("smoke", SMOKE, smoke_trials))
    rows = []
    for label, base, n in studies:
        for processes in (1, 2):
            _warm_loky(processes)
            rows.append(_one(tmp, label, base, n, "loky", processes, None))
            with distributed.LocalCluster(n_workers=processes, threads_per_worker=1,
                                          dashboard_address=None, silence_logs=40) as c:
                rows.append(_one(tmp, label, base, n, "dask", processes,
                                 c.scheduler_address))
    return rows


# -- the replay ------------------------------------------------------------------------

def _batches(times: list[float], cores: int) -> float:
    """Wall of runs in batches of ``cores``, each batch waiting for its slowest run."""
    return sum(max(times[i:i + cores]) for i in range(0, len(times), cores)) if times else 0.0


def _search(trials: list[float], width: int) -> float:
    """Trials (each its slowest seed's time) ``width`` at once, told in order."""
    told: list[float] = []
    for i, cost in enumerate(trials):
        start = told[i - width] if i >= width else 0.0
        told.append(max(start + cost, told[-1] if told else 0.0))
    return told[-1] if told else 0.0


def _race(runs: pd.DataFrame, first_stage: int, cores: int) -> float:
    """The race's stages: the first ``first_stage`` seeds, then one seed a stage for each
    contestant that has it, padded with the next seed (the look-ahead) to a batch."""
    by_seed = {n: list(g.compute_s) for n, g in runs.groupby("seed_index")}
    done, wall, n = set(), _batches(sum((by_seed.get(i, []) for i in range(first_stage)),
                                        []), cores), first_stage
    top = max(by_seed) if by_seed else -1
    while n <= top:
        todo = [] if n in done else list(by_seed.get(n, []))
        if todo:
            spare = (-len(todo)) % cores
            ahead = by_seed.get(n + 1, [])[:spare]
            if len(ahead) == len(by_seed.get(n + 1, [])) and ahead:
                done.add(n + 1)
            wall += _batches(todo + ahead, cores)
        n += 1
    return wall


def simulate_study(folder: Path, cores_list: tuple[int, ...]) -> dict[str, Any]:
    """Stage walls at each core count, replayed from ``folder``'s runs.csv and study file."""
    runs = pd.read_csv(folder / "runs.csv")
    best = json.loads((folder / "best.json").read_text())
    config = tomllib.loads(best["provenance"]["study_file"])
    first = int(config.get("confirm", {}).get("first_stage", 10))
    seeds = int(config.get("seeds_per_trial", 2))
    stage_of = {"screen": "screen", "search": "search", "confirm": "race", "check": "map"}
    stages = [s for s in ("screen", "search", "race", "map")
              if s in {stage_of[x] for x in runs.stage}]
    search = runs[runs.stage == "search"].groupby("trial").compute_s.max().tolist()
    wall: dict[int, dict[str, float]] = {}
    for cores in cores_list:
        wall[cores] = {
            "screen": _batches(list(runs[runs.stage == "screen"].compute_s), cores),
            "search": _search(search, max(1, cores // seeds)),
            "race": _race(runs[runs.stage == "confirm"], first, cores),
            "map": _batches(list(runs[runs.stage == "check"].compute_s), cores)}
        wall[cores] = {s: wall[cores][s] for s in stages}
    top = wall[cores_list[-1]]
    lead = max(top, key=top.get)
    return {"stages": stages, "wall": wall, "runs": len(runs),
            "cpu_h": runs.compute_s.sum() / 3600,
            "critical": _critical(top, lead, runs, first)}


def _critical(top: dict[str, float], lead: str, runs: pd.DataFrame, first: int) -> str:
    total = sum(top.values())
    race = runs[runs.stage == "confirm"]
    stages = max(0, int(race.seed_index.max()) + 1 - first) if len(race) else 0
    parts = ", ".join(f"{s} {100 * v / total:.0f}%" for s, v in top.items())
    race_text = (f"the race's {stages} sequential seed stages after its first {first} "
                 "(the one-seed look-ahead halves them at best; more cores do not)"
                 if stages else f"the race decided at its first stage ({first} seeds)")
    return (f"{lead} ({parts} of {total / 3600:.2f} h): {race_text}; the search's "
            "trials are all in flight at once, each waiting for its slowest seed")


# -- regret under concurrency ----------------------------------------------------------

def _concurrent_study(landscape: Any, sampler: Any, n: int, width: int,
                      seeds: tuple[int, int]) -> list[Any]:
    """Ask ``width`` trials ahead, tell in order (vpopt.study.concurrent's schedule)."""
    import optuna

    from vpopt.search.space import SearchSpace
    from vpopt.study.trials import suggest_viewpoint

    study = optuna.create_study(direction="maximize", sampler=sampler)
    config = type("C", (), {"search": SearchSpace()})()
    flight: list[tuple[Any, float]] = []
    asked = 0
    while asked < n or flight:
        if asked < n and len(flight) < width:
            trial = study.ask()
            vp = suggest_viewpoint(trial, config)
            flight.append((trial, float(np.mean(
                [landscape.noisy_score(vp.theta, vp.phi, s)[0] for s in seeds]))))
            asked += 1
            continue
        trial, value = flight.pop(0)
        study.tell(trial, value)
    return study.get_trials(deepcopy=False)


def _regret_one(objective: str, rep: int, width: int) -> dict[str, Any]:
    import optuna

    from vpopt.search.config import SamplerConfig
    from vpopt.search.factory import make_sampler
    from vpopt.search.gp import recommend
    from vpopt.search.space import SearchSpace, angular_distance

    warnings.simplefilter("ignore")
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    land, space = LANDSCAPES[objective], SearchSpace()
    sampler = make_sampler(SamplerConfig(), space, seed=rep)
    trials = _concurrent_study(land, sampler, 20, width, (1000 + 2 * rep, 1001 + 2 * rep))
    pts = np.array([[t.params["theta"], t.params["phi"], space.zone().radius[0]]
                    for t in trials])
    rec = recommend(space.zone(), pts, np.array([t.value for t in trials]), rep)[0]

    def near(theta: float, phi: float) -> float:
        return min(float(angular_distance([[theta, phi]], [[o.theta, o.phi]])[0])
                   for o in land.optima)

    best = max(float(land.expected(o.theta, o.phi)) for o in land.optima)
    return {"objective": objective, "width": width, "rep": rep,
            "angle": near(rec.theta, rec.phi),
            "gap": best - float(land.expected(rec.theta, rec.phi)),
            "hit": float(min(near(t.params["theta"], t.params["phi"]) for t in trials) < 10)}


def regret_rows(reps: int, widths: tuple[int, ...], n_jobs: int) -> list[dict[str, Any]]:
    """Held-out reps (1000..) of every landscape at every width."""
    jobs = [joblib.delayed(_regret_one)(o, 1000 + r, w) for o in LANDSCAPES
            for w in widths for r in range(reps)]
    return joblib.Parallel(n_jobs=n_jobs)(jobs)

