"""The objective contract: ``Objective`` (name, version, evaluate) over a frozen ``RunSpec``.

An objective scores one viewpoint for one seed. Everything else a run depends on travels
in one frozen :class:`RunSpec` (which objective, the budget, the scene, where runs are
cached), so the trial loop, the confirm stage, the grid and the runner pass one value
instead of five.

Contract of :class:`Objective` (in the spirit of Optuna's ``samplers/_base.py``):

- ``name``: a stable identifier, recorded in every ``RunResult.objective``.
- ``version``: part of every run key the objective writes. **Bump it on purpose** when
  the numbers an unchanged ``(spec, viewpoint, seed)`` produces change: the golden tests
  (``tests/objective/test_golden.py``) fail when numbers move without a bump. Editing
  code that does not change results (a new file, a refactor, a docstring) keeps it, so
  committed runs keep their keys.
- ``evaluate(spec, viewpoint, seed, *, progress=False) -> RunResult``: deterministic in
  its arguments (every random stream is derived from ``seed``; the objective owns its
  RNGs, callers pass none), independent of how many processes run beside it, and
  resumable: a finished run is returned from ``spec.runs_dir`` with ``cached = True``.
- ``finished(spec, viewpoint, seed) -> RunResult | None``: the stored result if the run
  is already done, without computing anything (the default: ``None``, never done).
- ``fidelity``: which rung of the fidelity ladder (``vpopt.objective.fidelity``) the
  objective is, e.g. ``"pixel"``, ``"world-model"``; ``""`` when it declares none.
- ``expected_cost_s``: the seconds one ``evaluate`` is expected to take on the project's
  2-core machine (``None``: not declared). A declaration for planning (a screen's or a
  study's budget), never a limit; docs/fidelity.md says how each rung's was measured.

Call order: a caller may call ``finished`` first (cheap) and ``evaluate`` always returns
the finished run itself if there is one, so calling only ``evaluate`` is always correct.
An objective instance holds no per-run state, so one instance serves every process.

An objective is named in study and grid files as ``module:attribute``; the attribute is
an ``Objective`` instance, or (for users' own code) a plain function with the legacy
signature ``f(viewpoint, seed, budget, runs_dir, scene=None) -> RunResult``, wrapped by
:class:`FunctionObjective` with version ``"unversioned"``. Instances are also callable
with that legacy signature, so ``vpopt.objective.evaluate(viewpoint, seed, budget,
runs_dir, scene)`` keeps working. This module imports neither torch nor pybullet.
"""

from __future__ import annotations

import abc
import dataclasses
import importlib
import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vpopt.objective.budget import Budget, get_budget
from vpopt.objective.result import RunResult
from vpopt.scene.config import SceneConfig
from vpopt.scene.viewpoint import Viewpoint

DEFAULT_OBJECTIVE = "vpopt.objective:evaluate"


@dataclass(frozen=True)
class RunSpec:
    """What a run is computed with, apart from its viewpoint and seed (picklable)."""

    objective: str = DEFAULT_OBJECTIVE
    budget: Budget = field(default_factory=lambda: get_budget("smoke"))
    scene: SceneConfig = field(default_factory=SceneConfig)
    runs_dir: str = "runs"

    def __post_init__(self) -> None:
        object.__setattr__(self, "runs_dir", str(self.runs_dir))
        self.budget.check_data(self.scene.episode_frames, self.scene.n_targets)

    def resolve(self) -> Objective:
        """The :class:`Objective` ``self.objective`` names."""
        return resolve_objective(self.objective)

    def replace(self, **changes: Any) -> RunSpec:
        return dataclasses.replace(self, **changes)


class Objective(abc.ABC):
    """A viewpoint score with a declared identity; see the module doc for the contract."""

    name: str = ""
    version: str = ""
    #: the rung of the fidelity ladder this objective is ("" if it declares none)
    fidelity: str = ""
    #: expected seconds per ``evaluate`` on the project's 2-core machine (None: unknown)
    expected_cost_s: float | None = None

    @abc.abstractmethod
    def evaluate(self, spec: RunSpec, viewpoint: Viewpoint, seed: int, *,
                 progress: bool = False) -> RunResult:
        """Score ``viewpoint`` for ``seed`` under ``spec`` (cached in ``spec.runs_dir``)."""

    def finished(self, spec: RunSpec, viewpoint: Viewpoint, seed: int) -> RunResult | None:
        """The stored result of this run, if it is finished; never computes."""
        return None

    def __call__(self, viewpoint: Viewpoint, seed: int, budget: Budget, runs_dir: Path | str,
                 scene: SceneConfig | None = None, progress: bool = False) -> RunResult:
        """The legacy signature: ``evaluate`` with a ``RunSpec`` built from the arguments."""
        spec = RunSpec(objective=self.name, budget=budget, scene=scene or SceneConfig(),
                       runs_dir=str(runs_dir))
        return self.evaluate(spec, viewpoint, seed, progress=progress)

    def __repr__(self) -> str:
        return f"<Objective {self.name} version {self.version}>"


class FunctionObjective(Objective):
    """A user's plain function with the legacy signature, as an ``Objective``.

    Its version is ``"unversioned"``: the function's own results decide its caching.
    """

    version = "unversioned"

    def __init__(self, ref: str, func: Callable[..., RunResult]) -> None:
        self.name, self.func = ref, func

    def evaluate(self, spec: RunSpec, viewpoint: Viewpoint, seed: int, *,
                 progress: bool = False) -> RunResult:
        return self.func(viewpoint, int(seed), spec.budget, Path(spec.runs_dir), spec.scene)


def _import(ref: str) -> Any:
    module_name, _, attr = ref.partition(":")
    if not module_name or not attr:
        raise ValueError(f"objective must be 'module:attribute', got {ref!r}")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"objective {ref!r}: cannot import module {module_name!r} ({exc})"
                         ) from None
    if not hasattr(module, attr):
        raise ValueError(f"objective {ref!r}: module {module_name!r} has no attribute "
                         f"{attr!r}")
    return getattr(module, attr)


_RESOLVED: dict[str, Objective] = {}


def resolve_objective(ref: str) -> Objective:
    """The :class:`Objective` named by ``'module:attribute'``; ``ValueError`` says what is
    wrong (no such module or attribute, not an objective, a function of another shape)."""
    if ref in _RESOLVED:
        return _RESOLVED[ref]
    target = _import(ref)
    if isinstance(target, Objective):
        objective = target
    elif inspect.isclass(target) or not callable(target):
        raise ValueError(f"objective {ref!r} is a {type(target).__name__}, not an Objective "
                         "instance or a function (viewpoint, seed, budget, runs_dir, scene)")
    else:
        try:
            inspect.signature(target).bind(None, 0, None, None, scene=None)
        except TypeError:
            raise ValueError(
                f"objective {ref!r} must accept (viewpoint, seed, budget, runs_dir, "
                f"scene=None), its signature is {inspect.signature(target)}") from None
        except ValueError:  # builtins without a signature: trust them
            pass
        objective = FunctionObjective(ref, target)
    _RESOLVED[ref] = objective
    return objective
