"""Fixtures for the vpopt.stats tests: small tidy frames shaped like the paper's Table III."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

#: The paper's Table III means, (theta, phi) -> score, in Table I order a..f.
TABLE_III = {(0.0, 30.0): -3.52, (45.0, 30.0): -3.77, (90.0, 30.0): -3.06,
             (0.0, 45.0): -3.89, (45.0, 45.0): -4.11, (90.0, 45.0): -3.83}


def make_runs(n_seeds: int = 4, sd: float = 0.2, seed: int = 0) -> pd.DataFrame:
    """One row per run: Table III means plus Gaussian seed noise, seeds 0..n_seeds-1."""
    rng = np.random.default_rng(seed)
    rows = [
        {"theta": t, "phi": p, "radius": 1.6, "seed": s, "score": mu + sd * rng.standard_normal()}
        for (t, p), mu in TABLE_III.items()
        for s in range(n_seeds)
    ]
    return pd.DataFrame(rows)


@pytest.fixture
def runs() -> pd.DataFrame:
    return make_runs()


@pytest.fixture
def runs_factory():
    """``make_runs`` itself, for tests that need other seeds or spreads (no conftest import)."""
    return make_runs


@pytest.fixture
def table_iii() -> dict[tuple[float, float], float]:
    return dict(TABLE_III)


@pytest.fixture
def curves() -> pd.DataFrame:
    """Long learning curves: 2 viewpoints x 3 seeds x 5 logged generations."""
    rng = np.random.default_rng(1)
    rows = [
        {"theta": t, "phi": 30.0, "seed": s, "generation": g,
         "reward": -6 + 0.5 * g + 0.3 * rng.standard_normal()}
        for t in (0.0, 90.0)
        for s in range(3)
        for g in range(0, 50, 10)
    ]
    return pd.DataFrame(rows)
