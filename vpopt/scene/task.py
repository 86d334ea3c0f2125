"""The reaching tasks: a red sphere at one of a scene's targets; reward ``-||x_target - x_tip||``.

Two ways to say where the targets are, one ``Task`` each:

- :class:`TableCornerTask`: named sites (``SceneConfig.target_corners``, the paper's four
  table corners and the shelf option's raised ones), the sphere resting on the table
  top (or floating a site's height above it);
- :class:`PositionTask`: any number of named positions of the sphere's centre
  (``SceneConfig.targets``, as a scene file lists them).

A scene with target regions (:mod:`vpopt.scene.regions`) gets a :class:`PositionTask`
of its named targets (perhaps none), and each episode puts the target at a drawn point
(``place``) instead of at an index (``reset``); :func:`episode_targets` says which episodes
a seed's CMA-ES fitness and logged evaluation run.

Neither holds a body: the target is drawn by the renderer from the
:class:`~vpopt.scene.interfaces.SceneState`. The episode total is the sum over its
frames (paper Eqs. 2 and 3), in metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from vpopt.scene.config import SITES, SceneConfig
from vpopt.scene.interfaces import Task
from vpopt.scene.parts import Target
from vpopt.scene.regions import check_disjoint, fitness_set, heldout_set

#: ``PositionTask.index`` while the target is at a drawn point, not a named target
DRAWN = -1

TARGET_RGBA = (0.9, 0.05, 0.05, 1.0)


class PositionTask(Task):
    """Targets at given centres; ``reset(index)`` picks one, ``place(position)`` puts the
    target anywhere (a region's draw). ``start``: where a task with no named target
    begins (a region's point), before its first ``place``."""

    def __init__(self, targets: Sequence[Target], start: Sequence[float] | None = None
                 ) -> None:
        if not targets and start is None:
            raise ValueError("a task needs at least one target")
        self._targets = tuple((t.name, np.array(t.position, dtype=float)) for t in targets)
        self._index = 0 if targets else DRAWN
        self._drawn = None if targets else np.array(start, dtype=float)

    @property
    def targets(self) -> tuple[tuple[str, np.ndarray], ...]:
        return tuple((name, pos.copy()) for name, pos in self._targets)

    @property
    def index(self) -> int:
        return self._index

    def reset(self, index: int) -> None:
        if isinstance(index, bool) or not isinstance(index, int | np.integer):
            raise ValueError(f"a target index must be an integer, got {index!r}")
        if not 0 <= index < len(self._targets):
            names = ", ".join(f"{i}: {n}" for i, (n, _) in enumerate(self._targets))
            raise ValueError(f"target index {index} is out of range; this scene has {names}")
        self._index = int(index)
        self._drawn = None

    def place(self, position: Sequence[float]) -> None:
        """Put the target's centre at ``position`` (metres); ``index`` becomes ``DRAWN``."""
        p = np.array(position, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"a target position must be 3 finite numbers, got {position!r}")
        self._index, self._drawn = DRAWN, p

    def _current(self) -> np.ndarray:
        return self._drawn if self._drawn is not None else self._targets[self._index][1]

    @property
    def target(self) -> np.ndarray:
        return self._current().copy()

    @property
    def name(self) -> str:
        return "drawn" if self._drawn is not None else self._targets[self._index][0]

    def reward(self, tip: np.ndarray) -> float:
        return -float(np.linalg.norm(self._current() - tip))


def site_position(site: str, radius: float, table_top: float = 0.0) -> np.ndarray:
    """Centre of a sphere of ``radius`` at a named site: it rests on the table (or floats
    the site's height above it), so its centre is one radius above that."""
    if site not in SITES:
        raise ValueError(f"unknown target corner {site!r}; allowed: {', '.join(SITES)}")
    x, y, height = SITES[site]
    return np.array([x, y, table_top + height + radius])


class TableCornerTask(PositionTask):
    """Targets at named table sites (the paper's corners), the sphere resting on the top."""

    def __init__(self, sites: Sequence[str], radius: float, table_top: float = 0.0) -> None:
        super().__init__([Target(s, tuple(site_position(s, radius, table_top))) for s in sites])


def named_targets(config: SceneConfig) -> tuple[Target, ...]:
    """The scene's fixed targets with their centres: its positions, or its table sites."""
    if config.targets:
        return config.targets
    radius = config.target_diameter / 2.0
    return tuple(Target(s, tuple(site_position(s, radius))) for s in config.target_corners)


def make_task(config: SceneConfig) -> PositionTask:
    """The scene's task: positions if it lists them, else its table sites; a region
    scene's task starts at its first place (a named target, else the first region's
    first extreme point)."""
    if config.targets:
        return PositionTask(config.targets)
    if config.target_corners:
        return TableCornerTask(config.target_corners, config.target_diameter / 2.0)
    return PositionTask((), start=config.target_regions[0].extreme_points()[0])


#: an episode's target: a named target's index, or a drawn centre ``(3,)``
EpisodeTarget = int | np.ndarray


@dataclass(frozen=True)
class EpisodeTargets:
    """The episodes of one seed's controller: ``fitness`` (each CMA-ES candidate's) and
    ``evaluation`` (the logged evaluations a score summarises, and the references)."""

    fitness: tuple[EpisodeTarget, ...]
    evaluation: tuple[EpisodeTarget, ...]
    #: whether fitness and evaluation are the same episodes (a scene with no region)
    shared: bool = False


def episode_targets(config: SceneConfig, seed: int) -> EpisodeTargets:
    """A scene with no region: every named target once, for fitness and evaluation alike
    (the paper's episodes). With regions: the named targets and ``fitness_targets``
    region points drawn from ``seed`` alone, and the scene's ``heldout_targets`` points
    (``vpopt.scene.regions``); ``ValueError`` if the two overlap."""
    if not config.has_regions:
        every = tuple(range(config.n_targets))
        return EpisodeTargets(every, every, shared=True)
    named = np.array([t.position for t in named_targets(config)], float).reshape(-1, 3)
    fit = fitness_set(named, config.target_regions, config.fitness_targets, seed)
    held = heldout_set(config.target_regions, config.heldout_targets)
    check_disjoint(fit, held)
    return EpisodeTargets(tuple(fit), tuple(held))
