"""``ReachEnv``: a robot, a task and a renderer, composed (panda-gym's ``RobotTaskEnv``).

The parts come from factories keyed by the ``SceneConfig`` (:func:`~vpopt.scene.robot.
make_robot`, :func:`~vpopt.scene.task.make_task`, :func:`~vpopt.scene.render.
make_renderer`; the seams are in :mod:`vpopt.scene.interfaces`). The env's own PyBullet
client holds only the arm, for IK; images come from a renderer, built at the first
``render`` or shared (``renderer=``: an evaluator draws all its envs' states in one
batch). Thousands of episodes run without reconnecting, and several envs live side by
side in one process.

Episode contract: ``reset(target=None, seed=None)`` puts the arm at the home pose and the
target at one of the scene's targets (an index, or its name; drawn from the env's RNG if
``None``, which ``seed`` re-seeds; a centre ``(3,)`` or a region's name or index puts it
at that point or a draw of that region), and returns the first image. Each of exactly
``episode_frames`` calls to ``step(action)`` moves the tip by ``clip(action, -max_step,
max_step)`` metres (per axis) through IK, renders, and returns ``-||x_target - x_tip||``
for the frame. There is no early termination. ``start_episode`` and ``apply`` do the same
without rendering.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vpopt.scene.config import SceneConfig
from vpopt.scene.interfaces import Camera, Renderer, SceneState
from vpopt.scene.render import make_renderer
from vpopt.scene.robot import make_robot
from vpopt.scene.sim import Simulator
from vpopt.scene.task import make_task
from vpopt.scene.viewpoint import Viewpoint


@dataclass
class StepResult:
    image: np.ndarray
    reward: float
    tip: np.ndarray
    frame: int
    done: bool


class ReachEnv:
    """The reaching scene seen from one ``Viewpoint`` (changeable with ``set_viewpoint``)."""

    def __init__(self, viewpoint: Viewpoint, config: SceneConfig | None = None,
                 seed: int | None = None, renderer: Renderer | None = None) -> None:
        self.config = config or SceneConfig()
        self.sim = Simulator()
        with self.sim.no_rendering():
            self.robot = make_robot(self.sim, self.config)
        self.task = make_task(self.config)
        self._renderer, self._owns_renderer = renderer, renderer is None
        self.viewpoint = viewpoint
        self._rng = np.random.default_rng(seed)
        self.frame = 0

    # --- episode ---------------------------------------------------------------------
    def _draw(self, place: int | None = None) -> np.ndarray:
        """A point of place ``place`` (a named target's centre, or a region's uniform
        draw; ``None``: a place drawn first), from the env's RNG."""
        cfg, named = self.config, len(self.config.named_targets)
        if place is None:
            place = int(self._rng.integers(cfg.n_targets))
        if place < named:
            self.task.reset(place)
            return self.task.target
        return cfg.target_regions[place - named].sample(self._rng, 1)[0]

    def start_episode(self, target: int | str | np.ndarray | None = None,
                      seed: int | None = None) -> int:
        """Home pose, target ``target`` (see the module doc; a centre ``(3,)`` puts it
        there, a region's name draws a point of it); returns the target's index
        (``vpopt.scene.task.DRAWN`` for a drawn point)."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        if isinstance(target, str):
            target = self.config.target_index(target)
        if target is None:
            target = self._draw() if self.config.has_regions else int(
                self._rng.integers(self.task.n_targets))
        elif (not isinstance(target, np.ndarray) and self.config.has_regions
              and len(self.config.named_targets) <= target < self.config.n_targets):
            target = self._draw(int(target))
        if isinstance(target, np.ndarray):
            self.task.place(target)
        else:
            self.task.reset(target)
        self.robot.reset()
        self.frame = 0
        return self.task.index

    def reset(self, target: int | str | None = None, seed: int | None = None, *,
              corner: str | None = None) -> np.ndarray:
        """``start_episode`` and the first image (``corner=``: the old name of ``target``)."""
        self.start_episode(corner if corner is not None else target, seed)
        return self.render()

    def step(self, action: np.ndarray) -> StepResult:
        if self.frame >= self.config.episode_frames:
            raise RuntimeError(
                f"episode is over after {self.config.episode_frames} frames; call reset()"
            )
        self.apply(action)
        tip = self.robot.tip_position()
        return StepResult(self.render(), self.task.reward(tip), tip, self.frame,
                          self.frame >= self.config.episode_frames)

    def apply(self, action: np.ndarray) -> None:
        """Move the tip without rendering (for benchmarks and image-blind baselines)."""
        a = np.asarray(action, dtype=float).reshape(3)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a}")
        step = self.config.max_step
        self.robot.move_tip(np.clip(a, -step, step))
        self.frame += 1

    def reward(self) -> float:
        return self.task.reward(self.robot.tip_position())

    def state(self) -> SceneState:
        """What the camera would see now (for a renderer's batch)."""
        return SceneState(self.robot.joint_angles(), tuple(float(v) for v in self.task.target))

    # --- camera ----------------------------------------------------------------------
    def set_viewpoint(self, viewpoint: Viewpoint) -> None:
        self.viewpoint = viewpoint

    def camera(self, size: int | None = None) -> Camera:
        cfg = self.config
        return Camera.from_viewpoint(self.viewpoint, cfg.look_at, cfg.fov,
                                     size or cfg.image_size)

    @property
    def renderer(self) -> Renderer:
        """The renderer this env draws with (built at first use unless one was shared)."""
        if self._renderer is None:
            self._renderer = make_renderer(self.config)
        return self._renderer

    def render(self, size: int | None = None) -> np.ndarray:
        """The image from the current viewpoint, uint8 ``(3, size, size)``."""
        return self.renderer.render(self.state(), self.camera(size))

    @property
    def tip(self) -> np.ndarray:
        return self.robot.tip_position()

    @property
    def target(self) -> np.ndarray:
        return self.task.target

    @property
    def target_index(self) -> int:
        return self.task.index

    @property
    def target_name(self) -> str:
        return self.task.name

    def close(self) -> None:
        self.sim.close()
        if self._owns_renderer and self._renderer is not None:
            self._renderer.close()

    def __enter__(self) -> ReachEnv:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
