"""``ReachEnv``: simulator + robot + task + camera, composed (panda-gym's ``RobotTaskEnv``).

One env owns one PyBullet client; ``reset`` and ``step`` reuse it, so thousands of episodes
run without reconnecting, and several envs can live in one process side by side.

Episode contract: ``reset(corner=None, seed=None)`` puts the arm at the home pose and the
target on a corner (given, or drawn from the env's RNG, which ``seed`` re-seeds), and returns
the first image. Each of exactly ``episode_frames`` calls to ``step(action)`` moves the tip
by ``clip(action, -max_step, max_step)`` metres (per axis) through IK, renders, and returns
``-||x_target - x_tip||`` for the frame. There is no early termination.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vpopt.scene.config import SceneConfig
from vpopt.scene.robot import Kuka
from vpopt.scene.sim import Simulator
from vpopt.scene.task import ReachTask
from vpopt.scene.viewpoint import Viewpoint

TABLE_RGBA = (0.82, 0.74, 0.6, 1.0)
#: Table top (z = 0 is the robot's base and the table surface), in the base frame; the legs
#: reach down to ``FLOOR_Z``.
TABLE_HALF = (0.6, 0.65, 0.025)
TABLE_CENTRE = (0.35, 0.0, -0.025)
FLOOR_Z = -0.75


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
                 seed: int | None = None) -> None:
        self.config = config or SceneConfig()
        self.sim = Simulator()
        with self.sim.no_rendering():
            self._build_static()
            self.robot = Kuka(self.sim, self.config.visual_detail)
            self.task = ReachTask(self.sim, self.config)
        self.viewpoint = viewpoint
        self._rng = np.random.default_rng(seed)
        self.frame = 0

    def _build_static(self) -> None:
        # Boxes, not table.urdf and the textured plane: same look, a fraction of the triangles.
        # No floor: TinyRenderer pays per covered pixel, and a floor filling the background
        # cost a third of the frame rate (measured: 1,490 vs 946 frames/s at 64x64).
        self.sim.create_box("table", TABLE_HALF, TABLE_CENTRE, TABLE_RGBA)
        for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
            x = TABLE_CENTRE[0] + sx * (TABLE_HALF[0] - 0.05)
            y = sy * (TABLE_HALF[1] - 0.05)
            self.sim.create_box(f"leg{i}", (0.03, 0.03, -FLOOR_Z / 2), (x, y, FLOOR_Z / 2),
                                TABLE_RGBA)

    # --- episode ---------------------------------------------------------------------
    def reset(self, corner: str | None = None, seed: int | None = None) -> np.ndarray:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        if corner is None:
            corner = self.config.target_corners[self._rng.integers(len(self.config.target_corners))]
        self.task.reset(corner)
        self.robot.reset()
        self.frame = 0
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

    # --- camera ----------------------------------------------------------------------
    def set_viewpoint(self, viewpoint: Viewpoint) -> None:
        self.viewpoint = viewpoint

    def render(self, size: int | None = None) -> np.ndarray:
        """The image from the current viewpoint, uint8 ``(3, size, size)``."""
        vp, cfg = self.viewpoint, self.config
        return self.sim.render(vp.eye(cfg.look_at), cfg.look_at, vp.up_vector(), cfg.fov,
                               size or cfg.image_size)

    @property
    def tip(self) -> np.ndarray:
        return self.robot.tip_position()

    @property
    def target(self) -> np.ndarray:
        return self.task.target

    def close(self) -> None:
        self.sim.close()

    def __enter__(self) -> ReachEnv:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
