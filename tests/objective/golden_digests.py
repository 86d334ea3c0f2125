"""Per-stage digests of a finished run directory: what the golden test compares.

Digests hash array *contents* (not file bytes: ``np.savez`` and ``torch.save`` write zip
timestamps), so the same numbers give the same digest on any day. Model digests depend on
the CPU kernels torch dispatches to, so the golden file is keyed by
:func:`numerics_key`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from vpopt.objective.digests import stage_digests


def numerics_key(compute: dict[str, str]) -> str:
    """``cpu/fp32/AVX2``: the resolved compute and torch's CPU kernel level."""
    import torch

    return f"{compute['device']}/{compute['precision']}/{torch.backends.cpu.get_cpu_capability()}"


GOLDEN_PATH = Path(__file__).with_name("golden") / "smoke.json"


def keyed_packages() -> dict[str, str]:
    """The package versions that are part of every run key."""
    from vpopt.objective.pipeline import _KEYED_PACKAGES
    from vpopt.objective.result import package_versions

    versions = package_versions()
    return {k: versions.get(k, "?") for k in _KEYED_PACKAGES}


def golden_cases() -> dict[str, dict[str, Any]]:
    """The golden runs: the paper scene from zero, the shelf scene from the reward model."""
    return {
        "paper-f-seed0": {"viewpoint": (90.0, 45.0, 1.8), "seed": 0, "scene": "paper",
                          "budget": {"precision": "fp32"}},
        "shelf-seed1-reward-model": {
            "viewpoint": (242.3, 10.0, 1.8), "seed": 1, "scene": "shelf",
            "budget": {"precision": "fp32", "controller_init": "reward_model"}},
    }


def run_case(name: str, runs_dir: Path) -> Any:
    """Evaluate golden case ``name`` into ``runs_dir``; its ``RunResult``."""
    import dataclasses

    from vpopt.objective import evaluate
    from vpopt.objective.budget import get_budget
    from vpopt.scene.config import SHELF_CORNERS, SceneConfig
    from vpopt.scene.viewpoint import Viewpoint

    case = golden_cases()[name]
    budget = dataclasses.replace(get_budget("smoke"), **case["budget"])
    scene = SceneConfig() if case["scene"] == "paper" else SceneConfig(
        target_corners=SHELF_CORNERS)
    return evaluate(Viewpoint(*case["viewpoint"]), case["seed"], budget, runs_dir, scene)


def write(names: list[str]) -> None:
    """Add this machine's numerics to the golden file (keys and data must agree)."""
    import json
    import tempfile

    golden = json.loads(GOLDEN_PATH.read_text()) if GOLDEN_PATH.exists() else {}
    for name in names:
        with tempfile.TemporaryDirectory() as tmp:
            r = run_case(name, Path(tmp))
            entry = golden.setdefault(name, {"cache_key": r.cache_key, "numerics": {},
                                             "packages": keyed_packages()})
            if entry["cache_key"] != r.cache_key:
                raise SystemExit(f"{name}: key {r.cache_key} != golden {entry['cache_key']}")
            entry["numerics"][numerics_key(r.compute)] = {
                "score": r.score, "stages": stage_digests(Path(r.run_dir)),
                "references": r.references}
    GOLDEN_PATH.parent.mkdir(exist_ok=True)
    GOLDEN_PATH.write_text(json.dumps(golden, indent=2, sort_keys=True) + "\n")


if __name__ == "__main__":
    import sys

    if sys.argv[1:2] != ["--write"]:
        raise SystemExit("usage: python tests/objective/golden_digests.py --write [NAME ...]")
    write(sys.argv[2:] or sorted(golden_cases()))
