"""Helpers shared by the search tests: study files in tmp dirs, the CLI, trial snapshots."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import optuna

ROOT = Path(__file__).resolve().parents[2]
SYNTHETIC = Path(__file__).with_name("synthetic.toml")
MF_SCREEN = "vpopt.objective.synthetic:wrapped_peak_screen"
#: a small multi-fidelity study: 8 decision trials after a 64-point screen; with
#: explore_lengthscale 20 the default zone needs >= 43 screen points
MF_STUDY = {"n_trials": 8, "warm_start": False, "sampler__n_startup_trials": 4,
            "sampler__explore_lengthscale": 20.0, "confirm__n_candidates": 1,
            "fidelities__screen": MF_SCREEN, "fidelities__screen_points": 64,
            "fidelities__decision": "objective"}


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return repr(v)


def toml_dumps(data: dict[str, Any]) -> str:
    """A minimal TOML writer: top-level scalars, then one level of tables."""
    lines = [f"{k} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for key, table in data.items():
        if isinstance(table, dict):
            lines.append(f"\n[{key}]")
            lines += [f"{k} = {_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def study_data(tmp_path: Path, **changes: Any) -> dict[str, Any]:
    """The synthetic study file as a dict, with reports/runs under ``tmp_path``.

    ``changes`` keys may name a table entry as ``table__key`` (``search__tilt=[0, 95]``);
    a value of ``None`` deletes the key.
    """
    data = tomllib.loads(SYNTHETIC.read_text())
    data["reports_dir"] = str(tmp_path / "reports")
    data["runs_dir"] = str(tmp_path / "runs")
    for key, value in changes.items():
        table, _, sub = key.partition("__")
        target = data.setdefault(table, {}) if sub else data
        name = sub or table
        if value is None:
            target.pop(name, None)
        else:
            target[name] = value
    return data


def write_study(tmp_path: Path, file_name: str = "study.toml", **changes: Any) -> Path:
    path = tmp_path / file_name
    tmp_path.mkdir(parents=True, exist_ok=True)
    path.write_text(toml_dumps(study_data(tmp_path, **changes)))
    return path


def cli_env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra)
    return env


def run_cli(*args: str, cwd: Path, timeout: float = 120, **env: str
            ) -> subprocess.CompletedProcess[str]:
    """``python -m vpopt.cli study ARGS`` in a subprocess (no progress bar)."""
    cmd = [sys.executable, "-m", "vpopt.cli", "study", *args, "--no-progress"]
    return subprocess.run(cmd, cwd=cwd, env=cli_env(**env), capture_output=True, text=True,
                          timeout=timeout, check=False)


def _default_sigint() -> None:
    # A shell's background jobs start with SIGINT ignored, and Python then installs no
    # KeyboardInterrupt handler: the child must get SIGINT as a terminal's Ctrl-C gives it.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def popen_cli(*args: str, cwd: Path, **env: str) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "vpopt.cli", "study", *args, "--no-progress"]
    return subprocess.Popen(cmd, cwd=cwd, env=cli_env(**env), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)


def alive(pid: int) -> bool:
    """Whether process ``pid`` still exists (signal 0 probes without sending)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def sqlite_url(tmp_path: Path, name: str = "synthetic") -> str:
    return f"sqlite:///{tmp_path / 'reports' / name / 'study.db'}"


def snapshot(url: str, name: str) -> list[tuple[Any, ...]]:
    """Every trial of a stored study as comparable tuples (number, state, params, value)."""
    storage = optuna.storages.RDBStorage(url)
    try:
        study = optuna.load_study(study_name=name, storage=storage)
        return [(t.number, t.state.name, sorted(t.params.items()), t.value,
                 len(t.user_attrs.get("runs", []))) for t in study.get_trials(deepcopy=False)]
    finally:
        storage.engine.dispose()


def calls(tmp_path: Path) -> list[str]:
    """Cache keys of every synthetic run actually computed (not served from cache)."""
    log = tmp_path / "runs" / "synthetic" / "calls.log"
    return [line.split()[0] for line in log.read_text().splitlines()] if log.exists() else []
