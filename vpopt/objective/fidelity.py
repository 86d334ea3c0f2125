"""The fidelity ladder: viewpoint scores from seconds to days, each an ``Objective``.

Each rung is an :class:`~vpopt.objective.base.Objective` with a declared ``name``,
``version``, ``fidelity`` label and ``expected_cost_s`` (seconds per run on the project's
2-core machine, docs/fidelity.md), named in study and grid files as
``vpopt.objective.fidelity:<rung>``. From cheap to dear:

==============  ===============================================  =====================
rung            what it scores                                   uses simulator state?
==============  ===============================================  =====================
pixel_probe     how well the view's pixels give ``target - tip``  yes (regression target)
                (PCA + random ReLU features + ridge; no training
                per view beyond the ridge fit): what a view SHOWS
latent_probe    how well the view's own VAE latents give          yes (regression target)
                ``target - tip`` (ridge): what the VAE KEEPS
reward_model    the world model (VAE + MDN-RNN) and the           no
                controller the reward model fits, before CMA-ES
                (``standard`` at 0 generations), reward units
standard        the world-model objective at ``standard``         no
paper           the world-model objective at ``paper``            no
==============  ===============================================  =====================

The probes are higher-is-better ``-RMSE`` in metres; the other three score in the
world-model objective's reward units (the top-quartile mean of episode totals). A rung
that trains a world model runs at its ``preset`` budget: it keeps ``spec.budget`` when
that budget derives from the preset (``standard`` or ``standard+custom``), and otherwise
uses the preset itself; ``standard`` and ``paper`` are the world-model objective itself
(``vpopt.objective:evaluate``), so their runs keep today's keys and every committed run is
found, never recomputed. The pixel probe ignores the budget (its ``ProbeSettings`` are
its identity).

``LADDER`` maps each rung's short name to its instance; ``rung(name)`` looks one up.
``pixel_probe_fast`` is the pixel probe at ``FAST_SETTINGS`` (half the CPU a view, for a
screen on a shared machine), its own objective and cache key, not in ``LADDER``.
This module imports neither torch nor pybullet; the rungs import them when they run.
"""

from __future__ import annotations

from pathlib import Path

from vpopt.objective.base import Objective, RunSpec
from vpopt.objective.budget import Budget, get_budget
from vpopt.objective.cache import load_json, run_key, save_json
from vpopt.objective.pixel_probe import (
    FAST_SETTINGS,
    ProbeSettings,
    pixel_probe_details,
    simulate_rollouts,
)
from vpopt.objective.result import RunResult, package_versions
from vpopt.scene.viewpoint import Viewpoint

_MODULE = "vpopt.objective.fidelity"
#: packages whose versions decide a pixel probe's numbers (part of its key)
_PROBE_PACKAGES = ("numpy", "scipy", "scikit-learn", "pybullet")


class Rung(Objective):
    """An objective on the ladder: ``short`` name, what it ``measures``, whether it
    ``uses_simulator_state``, and the budget ``preset`` it runs at (``None``: none)."""

    short: str = ""
    measures: str = ""
    uses_simulator_state: bool = False
    preset: str | None = None

    def budget_for(self, spec: RunSpec) -> Budget:
        """``spec.budget`` if it derives from the rung's preset (or there is none), else
        the preset; see the module doc."""
        if self.preset is None or spec.budget.name in (self.preset, f"{self.preset}+custom"):
            return spec.budget
        return get_budget(self.preset)


class PixelProbeRung(Rung):
    """:mod:`vpopt.objective.pixel_probe` for one view, cached as
    ``runs_dir/pixel-probe/<key>.json`` (key: name, version, viewpoint, seed, scene,
    settings, package versions)."""

    short, fidelity, version = "pixel_probe", "pixel", "1"
    name = f"{_MODULE}:pixel_probe"
    measures = "held-out error of a ridge probe from the view's pixels to target - tip"
    uses_simulator_state = True
    #: docs/fidelity.md: one view (1.6 CPU s) plus its seed's simulation (3.8 CPU s), when
    #: no earlier view of the seed in this process left the simulation cached
    expected_cost_s = 6.0

    def __init__(self, settings: ProbeSettings | None = None, attribute: str = "pixel_probe",
                 expected_cost_s: float | None = None) -> None:
        self.settings = settings or ProbeSettings()
        self.name = f"{_MODULE}:{attribute}"
        if expected_cost_s is not None:
            self.expected_cost_s = float(expected_cost_s)

    def _path(self, spec: RunSpec, viewpoint: Viewpoint, seed: int) -> tuple[Path, str]:
        versions = package_versions()
        key = run_key({"objective": self.name, "version": self.version,
                       "viewpoint": viewpoint.to_dict(), "seed": int(seed),
                       "scene": spec.scene.to_dict(), "settings": self.settings.to_dict(),
                       "packages": {k: versions.get(k, "?") for k in _PROBE_PACKAGES}})
        return Path(spec.runs_dir) / "pixel-probe" / f"{key}.json", key

    def finished(self, spec: RunSpec, viewpoint: Viewpoint, seed: int) -> RunResult | None:
        stored = load_json(self._path(spec, viewpoint, seed)[0])
        if stored is None:
            return None
        result = RunResult.from_dict(stored)
        result.cached = True
        return result

    def evaluate(self, spec: RunSpec, viewpoint: Viewpoint, seed: int, *,
                 progress: bool = False) -> RunResult:
        done = self.finished(spec, viewpoint, seed)
        if done is not None:
            return done
        path, key = self._path(spec, viewpoint, seed)
        misses = simulate_rollouts.cache_info().misses
        row = pixel_probe_details(spec.scene, [viewpoint], int(seed), self.settings)[0]
        # The seed's rollouts are simulated once per process and shared by every view
        # drawn there (a screen's views): only the call that simulated them pays for it,
        # so a screen's summed timings count the simulation once per process.
        simulated = simulate_rollouts.cache_info().misses > misses
        refs = {"blind": -row["blind_rmse"], "oracle": 0.0}
        result = RunResult(
            viewpoint=viewpoint.to_dict(), seed=int(seed), budget=spec.budget.to_dict(),
            scene=spec.scene.to_dict(), score=row["score"], curve=[], references=refs,
            normalised_score=1.0 - row["rmse"] / row["blind_rmse"],
            probe={**row, "settings": self.settings.to_dict()},
            timings={"simulate_s": row["simulate_s"] if simulated else 0.0,
                     "render_s": row["render_s"], "fit_s": row["fit_s"]},
            run_dir=str(path.parent), cache_key=key, objective=self.name)
        save_json(path, result.to_dict())
        return result


class WorldRung(Rung):
    """A rung of :mod:`vpopt.objective.world_rungs` (``latent_probe``, ``reward_model``)."""

    fidelity, version, preset = "world-model", "1", "standard"

    def __init__(self, preset: str | None = "standard") -> None:
        self.preset = preset

    def finished(self, spec: RunSpec, viewpoint: Viewpoint, seed: int) -> RunResult | None:
        from vpopt.objective import world_rungs

        return world_rungs.finished(spec, viewpoint, seed, self.budget_for(spec), self.short,
                                    self.name, self.version)

    def evaluate(self, spec: RunSpec, viewpoint: Viewpoint, seed: int, *,
                 progress: bool = False) -> RunResult:
        from vpopt.objective import world_rungs

        return world_rungs.evaluate(spec, viewpoint, seed, self.budget_for(spec), self.short,
                                    self.name, self.version, progress)


class LatentProbeRung(WorldRung):
    short, fidelity = "latent_probe", "latent"
    name = f"{_MODULE}:latent_probe"
    measures = "held-out error of a ridge probe from the view's VAE latents to target - tip"
    uses_simulator_state = True
    #: docs/fidelity.md: data + VAE at standard, one process (191-227 s measured)
    expected_cost_s = 225.0


class RewardModelRung(WorldRung):
    short, fidelity = "reward_model", "controller-init"
    name = f"{_MODULE}:reward_model"
    measures = "episode totals of the reward model's controller before CMA-ES"
    #: docs/fidelity.md: data + VAE + MDN-RNN + start at standard, one process (230-269 s)
    expected_cost_s = 245.0


class WorldModelRung(Rung):
    """The world-model objective (``vpopt.objective:evaluate``) at ``preset``: same runs,
    same keys; only the fidelity and cost are declared here."""

    fidelity = "world-model"
    measures = "top-quartile mean of the CMA-ES controller's logged episode totals"

    def __init__(self, preset: str, expected_cost_s: float) -> None:
        self.short = self.preset = preset
        self.name = f"{_MODULE}:{preset}"
        self.fidelity = f"world-model/{preset}"
        self.expected_cost_s = float(expected_cost_s)

    @property
    def version(self) -> str:  # type: ignore[override]
        from vpopt.objective.pipeline import VERSION

        return VERSION

    def _spec(self, spec: RunSpec) -> RunSpec:
        return spec.replace(budget=self.budget_for(spec))

    def finished(self, spec: RunSpec, viewpoint: Viewpoint, seed: int) -> RunResult | None:
        from vpopt.objective.pipeline import WORLD_MODEL

        return WORLD_MODEL.finished(self._spec(spec), viewpoint, seed)

    def evaluate(self, spec: RunSpec, viewpoint: Viewpoint, seed: int, *,
                 progress: bool = False) -> RunResult:
        from vpopt.objective.pipeline import WORLD_MODEL

        return WORLD_MODEL.evaluate(self._spec(spec), viewpoint, seed, progress=progress)


pixel_probe = PixelProbeRung()
#: the pixel probe with ``FAST_SETTINGS``: a variant for screens on a shared machine (the
#: same rung of the ladder, not in ``LADDER``; its own cache key)
pixel_probe_fast = PixelProbeRung(FAST_SETTINGS, "pixel_probe_fast", 3.0)
latent_probe = LatentProbeRung()
reward_model = RewardModelRung()
#: docs/signal.md: median 293 s a run with two runs sharing the 2 cores
standard = WorldModelRung("standard", 293.0)
#: not measured: an estimate (VAE 200 epochs on 100,000 frames, 10,000 x 24 CMA-ES
#: generations at about 800 frames/s), about 2.3 days
paper = WorldModelRung("paper", 2.0e5)

#: every rung by short name, cheapest first
LADDER: dict[str, Rung] = {r.short: r for r in (pixel_probe, latent_probe, reward_model,
                                                standard, paper)}


def rung(name: str) -> Rung:
    """The rung called ``name`` (a short name, or its ``module:attribute`` name)."""
    for short, r in LADDER.items():
        if name in (short, r.name):
            return r
    raise ValueError(f"unknown fidelity rung {name!r}; allowed: {', '.join(LADDER)}")
