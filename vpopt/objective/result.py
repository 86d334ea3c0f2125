"""``RunResult``: everything one evaluation of f(theta, phi) produced, serialisable to JSON.

Contract shared by every objective (the real pipeline and the synthetic ones in
``vpopt.objective.synthetic``): ``evaluate(viewpoint, seed, budget, runs_dir, scene=None)``
returns a ``RunResult``. The search and grid layers read ``score``, ``curve`` and the
provenance fields; nothing else is required of an objective.
"""

from __future__ import annotations

import dataclasses
import json
import platform
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any

import numpy as np

_PACKAGES = ("vpopt", "torch", "pybullet", "cma", "optuna", "numpy", "scipy", "scikit-learn",
             "pandas", "joblib")


def package_versions() -> dict[str, str]:
    """Versions of the packages that decide a result, plus Python and the machine."""
    out = {"python": platform.python_version(), "machine": platform.machine()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def keyed_versions(names: tuple[str, ...], compute: dict[str, str],
                   versions: dict[str, str] | None = None) -> dict[str, str]:
    """The versions of ``names`` that a run key names, for a run that computes on
    ``compute["device"]``. On the CPU, torch's build label is dropped for ``+cpu``: the
    CPU build (``2.13.0+cpu``, every committed run's) and PyPI's CUDA build
    (``2.13.0+cu130``, what a bare ``pip install torch==2.13.0`` takes) computed the same
    bits on a CPU, stage by stage (``benchmarks/wheel_bits.py``, docs/changelog.md), so
    one run must not be keyed apart by the wheel it came from. On CUDA the label stays:
    there the CUDA release is part of the numbers. Results still record the label
    (``package_versions``, the default ``versions``)."""
    versions = package_versions() if versions is None else versions
    out = {k: versions.get(k, "?") for k in names}
    if compute.get("device") == "cpu" and out.get("torch", "?") not in ("?", "not installed"):
        out["torch"] = out["torch"].split("+", 1)[0] + "+cpu"
    return out


def top_quartile_mean(rewards: Any) -> float:
    """Mean of the largest 25% of ``rewards`` (the paper's Table III score).

    The paper sorts its 2,000 logged rewards and averages the largest 500. For a length
    ``n`` that is not a multiple of 4 the top ``ceil(n / 4)`` values are averaged, so one
    value is its own score. Raises ``ValueError`` for an empty or non-finite input.
    """
    r = np.asarray(rewards, dtype=float).ravel()
    if r.size == 0:
        raise ValueError("top_quartile_mean needs at least one reward, got an empty array")
    if not np.all(np.isfinite(r)):
        raise ValueError(f"top_quartile_mean got non-finite rewards: {r[~np.isfinite(r)][:5]}")
    k = -(-r.size // 4)
    return float(np.sort(r)[-k:].mean())


@dataclass
class RunResult:
    """One run (one viewpoint, one seed, one budget). ``curve`` is ``[(generation, reward)]``."""

    viewpoint: dict[str, float]
    seed: int
    budget: dict[str, Any]
    scene: dict[str, Any]
    score: float
    curve: list[tuple[int, float]]
    timings: dict[str, float] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=package_versions)
    references: dict[str, float] = field(default_factory=dict)
    normalised_score: float | None = None
    probe: dict[str, Any] = field(default_factory=dict)
    checkpoints: dict[str, str] = field(default_factory=dict)
    run_dir: str = ""
    cache_key: str = ""
    objective: str = "vpopt.objective:evaluate"
    cached: bool = False
    #: "ok", or "collapsed": every VAE attempt collapsed and the run scores as image-blind
    status: str = "ok"
    #: how the controller was trained (``pipeline.controller_record``)
    controller: dict[str, Any] = field(default_factory=dict)
    #: the resolved ``{"device", "precision"}`` the networks ran in
    compute: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["curve"] = [[int(g), float(r)] for g, r in self.curve]
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunResult:
        names = {f.name for f in dataclasses.fields(cls)}
        kwargs = {k: v for k, v in data.items() if k in names}
        kwargs["curve"] = [(int(g), float(r)) for g, r in kwargs.get("curve", [])]
        return cls(**kwargs)
