"""A finished run is found on any machine: ``auto`` compute is one request everywhere.

``vpopt.objective.evaluate`` keys a run directory by, among the rest, the device and
precision its ``auto`` settings *resolve to* on the machine at hand (``cpu/bf16`` on a CPU
with AMX or AVX512-BF16, ``cpu/fp32`` on one without, ``cuda/bf16`` with a GPU), because
the numbers differ: a study started on one machine and resumed on another would
otherwise recompute every finished run. Measured on this project: the committed
`standard` runs of a Xeon with AMX were all missed by an AMD EPYC without bf16 units.

The rule here: when the budget asks for ``device = "auto"`` or ``precision = "auto"``,
the request is "whatever this machine does best", and a run already finished under any
resolution the request admits answers it. :func:`finished_run` looks the run up under
each admitted resolution in the fixed order of ``RESOLUTIONS`` (the local one included,
not first), so every machine holding the same run directories gets the same answer. The
record keeps the resolution it was computed with (``RunResult.compute``) and ``runs.csv``
shows it per run, so a report states which machines' numerics are mixed. An explicit
setting (``precision = "fp32"``) admits only itself. Written here rather than in
``vpopt.objective`` so that the objective's code, and with it every committed run's key,
stays as it is.
"""

from __future__ import annotations

from pathlib import Path

from vpopt.objective.budget import Budget
from vpopt.objective.result import RunResult
from vpopt.scene.config import SceneConfig
from vpopt.scene.viewpoint import Viewpoint

#: Every (device, precision) a run can resolve to, in lookup order.
RESOLUTIONS = (("cpu", "bf16"), ("cpu", "fp32"), ("cuda", "bf16"), ("cuda", "fp32"))


def admitted(budget: Budget) -> list[dict[str, str]]:
    """The resolutions ``budget``'s device and precision settings admit."""
    return [{"device": d, "precision": p} for d, p in RESOLUTIONS
            if budget.device in ("auto", d) and budget.precision in ("auto", p)]


def finished_run(viewpoint: Viewpoint, seed: int, budget: Budget, runs_dir: Path | str,
                 scene: SceneConfig | None = None) -> RunResult | None:
    """The stored result of this run under the first admitted resolution that has one."""
    from vpopt.objective.cache import load_json, run_key
    from vpopt.objective.pipeline import run_payload

    payload = run_payload(viewpoint, int(seed), budget, scene or SceneConfig())
    for compute in admitted(budget):
        stored = load_json(Path(runs_dir) / run_key({**payload, "compute": compute}) /
                           "result.json")
        if stored is not None:
            result = RunResult.from_dict(stored)
            result.cached = True
            return result
    return None
