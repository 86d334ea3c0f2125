"""A reader that closes the pipe first (``vpopt ... | head -0``) ends every printing command
quietly with status 141, whatever the environment says about buffering.

Each command runs in a real subprocess whose stdout is a pipe with no reader left, so its
first write fails (EPIPE) deterministically. PYTHONUNBUFFERED is removed on purpose: with
it set, a write fails inside the command, where it was always handled; without it, the
write fails only at the final flush, which is where the bug was (status 120 and
``Exception ignored ... BrokenPipeError`` on stderr).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from vpopt.cli import COMMANDS

ROOT = Path(__file__).resolve().parents[1]

PRINTING = [
    ["--help"],
    [],  # no command: the top-level help, then status 2 if the reader were there
    *([name, "--help"] for name in COMMANDS),
    ["status", str(ROOT / "studies" / "sphere-standard.toml")],
]


def _env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}


def _run_into_closed_pipe(argv: list[str]) -> tuple[int, bytes]:
    read, write = os.pipe()
    os.close(read)  # the reader has gone before the command writes a byte
    try:
        proc = subprocess.run([sys.executable, "-m", "vpopt.cli", *argv], stdout=write,
                              stderr=subprocess.PIPE, cwd=ROOT, env=_env(), timeout=120,
                              check=False)
    finally:
        os.close(write)
    return proc.returncode, proc.stderr


@pytest.mark.parametrize("argv", PRINTING, ids=[" ".join(a[:2]) or "(none)" for a in PRINTING])
def test_a_closed_pipe_ends_the_command_quietly(argv):
    status, err = _run_into_closed_pipe(argv)
    assert status == 141, (status, err.decode())
    assert err == b"", err.decode()


def test_a_reader_that_stays_still_gets_everything():
    """The handling does not swallow output: with a reader, --help arrives whole and exits 0."""
    proc = subprocess.run([sys.executable, "-m", "vpopt.cli", "study", "--help"],
                          capture_output=True, cwd=ROOT, env=_env(), timeout=120, check=False)
    assert proc.returncode == 0
    assert b"--n-trials" in proc.stdout and b"optuna-dashboard" in proc.stdout
