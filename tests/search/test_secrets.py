"""No password of a storage URL or scheduler address is recorded or printed."""

from __future__ import annotations

import subprocess
import sys
import uuid
from pathlib import Path

import optuna
import pytest
from search_helpers import ROOT, cli_env, write_study

from vpopt.masking import mask_text, scrub

PASSWORD = "s3cretpw"
#: trust authentication on the test server: any password is accepted, so one is planted
PG_URL = f"postgresql://postgres:{PASSWORD}@127.0.0.1:5432/test"


def _vpopt(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "vpopt.cli", *args], cwd=cwd,
                          env=cli_env(), capture_output=True, text=True, timeout=180,
                          check=False)


def _files_with(folder: Path, secret: str) -> list[str]:
    return [str(p) for p in folder.rglob("*") if p.is_file() and secret.encode() in
            p.read_bytes()]


@pytest.mark.parametrize("text, masked", [
    (PG_URL, "postgresql://postgres:***@127.0.0.1:5432/test"),
    (f'url = "postgresql+psycopg://a:{PASSWORD}@h/db" # x',
     'url = "postgresql+psycopg://a:***@h/db" # x'),
    (f"tcp://u:{PASSWORD}@host:8786 and tcp://host:8786",
     "tcp://u:***@host:8786 and tcp://host:8786"),
    (f"postgresql://h/db?user=a&password={PASSWORD}", "postgresql://h/db?user=a&password=***"),
    ("postgresql://postgres@127.0.0.1/test", "postgresql://postgres@127.0.0.1/test"),
    ("sqlite:////tmp/x.db", "sqlite:////tmp/x.db"),
])
def test_mask_text(text, masked):
    assert mask_text(text) == masked
    assert scrub({"a": [text, 1, (text,)]}) == {"a": [masked, 1, (masked,)]}


@pytest.mark.postgres
def test_a_planted_password_is_in_nothing_written_or_printed(tmp_path):
    import psycopg

    try:
        psycopg.connect(PG_URL, connect_timeout=3).close()
    except psycopg.OperationalError as exc:
        pytest.skip(f"PostgreSQL unreachable: {exc}".splitlines()[0])
    name = f"vpopt-secret-{uuid.uuid4().hex[:10]}"
    path = write_study(tmp_path, name=name, n_trials=4, warm_start=False,
                       sampler__n_startup_trials=2, confirm__n_candidates=1,
                       storage__url=PG_URL)
    assert PASSWORD in path.read_text()  # in the file, and on the command line below
    printed = []
    try:
        for args in (("study", str(path), "--storage", PG_URL, "--no-progress"),
                     ("report", str(tmp_path / "reports" / name), "--no-renders"),
                     ("status", str(path)), ("status", str(path), "--storage", PG_URL)):
            done = _vpopt(*args, cwd=tmp_path)
            assert done.returncode == 0, done.stderr
            printed.append(done.stdout + done.stderr)
        bad = _vpopt("study", str(path), "--scheduler", f"tcp://u:{PASSWORD}@127.0.0.1:9",
                     cwd=tmp_path)
        assert bad.returncode != 0 and "tcp://u:***@127.0.0.1:9" in bad.stderr
        printed.append(bad.stdout + bad.stderr)
    finally:
        storage = optuna.storages.RDBStorage(PG_URL)
        optuna.delete_study(study_name=name, storage=storage)
        storage.engine.dispose()
    report = tmp_path / "reports" / name
    assert (report / "best.json").exists() and (report / "summary.md").exists()
    assert "postgres:***@127.0.0.1" in (report / "best.json").read_text()
    assert _files_with(tmp_path / "reports", PASSWORD) == []
    assert _files_with(tmp_path / "runs", PASSWORD) == []
    assert all(PASSWORD not in out for out in printed), printed
    assert "postgres:***@" in printed[0] and "postgres:***@" in printed[2]


def test_a_grid_records_no_password_from_its_command_line(tmp_path, monkeypatch):
    from vpopt.experiment.grid import run_grid
    from vpopt.experiment.grid_config import load_grid

    path = tmp_path / "g.toml"
    path.write_text(f'name = "syn"\nobjective = "vpopt.objective.synthetic:wrapped_peak"\n'
                    f'seeds = 1\nn_jobs = 1\nruns_dir = "{tmp_path / "runs"}"\n'
                    f'reports_dir = "{tmp_path / "reports"}"\n'
                    f'# was: scheduler = "tcp://u:{PASSWORD}@host:8786"\n'
                    '[grid]\nthetas = [0]\nphis = [30]\n[budget]\npreset = "smoke"\n')
    monkeypatch.setattr(sys, "argv", ["vpopt", "grid", str(path), "--storage-note",
                                      f"postgresql://a:{PASSWORD}@h/db"])
    run_grid(load_grid(path), progress=False)
    assert _files_with(tmp_path / "reports", PASSWORD) == []
    assert "a:***@h/db" in (tmp_path / "reports" / "syn" / "grid.json").read_text()


def test_the_repository_has_no_planted_password():
    assert not any(PASSWORD in p.read_text(errors="ignore")
                   for p in (ROOT / "reports").rglob("*.json"))
