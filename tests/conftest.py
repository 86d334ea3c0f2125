"""Fixtures every test folder shares."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def _painted(n_roll, seed, shows=True):
    """Rollouts ``(R, 4, 3, 16, 16)`` uint8 on noise; ``shows``: a bright 4x4 block in the
    target's corner of every frame (a view that shows it), else noise only (one that hides
    it)."""
    rng = np.random.default_rng(seed)
    corners = np.arange(n_roll) % 4
    frames = rng.integers(0, 120, (n_roll, 4, 3, 16, 16), dtype=np.uint8)
    if shows:
        for r, c in enumerate(corners):
            y, x = (c // 2) * 12, (c % 2) * 12
            frames[r, :, 0, y:y + 4, x:x + 4] = 255
    return frames, corners


@pytest.fixture
def painted():
    """:func:`_painted`: synthetic rollouts whose frames show (or hide) the target's corner,
    for the probes' known truths."""
    return _painted


def _benchmark(name: str):
    sys.path.insert(0, str(BENCHMARKS))  # the scripts import their sibling modules
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # a dataclass looks its module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def benchmark_module():
    """Load a script of ``benchmarks/`` as a module: ``benchmark_module("bench_nested")``
    (the benchmarks are scripts, not a package)."""
    return _benchmark
