"""The reaching task: a red sphere on one of four table corners; reward ``-||x_target - x_tip||``.

The episode total is the sum over its frames (paper Eqs. 2 and 3), in metres.
"""

from __future__ import annotations

import numpy as np

from vpopt.scene.config import SITES, SceneConfig
from vpopt.scene.sim import Simulator

TARGET_RGBA = (0.9, 0.05, 0.05, 1.0)


class ReachTask:
    """Owns the target body; ``reset(corner)`` moves it, ``reward(tip)`` scores one frame."""

    def __init__(self, sim: Simulator, config: SceneConfig, table_top: float = 0.0) -> None:
        self.sim = sim
        self.corners = config.target_corners
        self.radius = config.target_diameter / 2.0
        self.table_top = table_top
        self.corner = self.corners[0]
        sim.create_sphere("target", self.radius, self.position_of(self.corner), TARGET_RGBA)

    def position_of(self, corner: str) -> np.ndarray:
        if corner not in SITES:
            raise ValueError(f"unknown target corner {corner!r}; allowed: {', '.join(SITES)}")
        x, y, height = SITES[corner]
        # The sphere rests on the table (or floats ``height`` above it): its centre is one
        # radius above that.
        return np.array([x, y, self.table_top + height + self.radius])

    def reset(self, corner: str) -> None:
        if corner not in self.corners:
            raise ValueError(
                f"target corner {corner!r} is not in this scene; allowed: {', '.join(self.corners)}"
            )
        self.corner = corner
        self.sim.set_base_position("target", self.position_of(corner))

    @property
    def target(self) -> np.ndarray:
        return self.position_of(self.corner)

    def reward(self, tip: np.ndarray) -> float:
        return -float(np.linalg.norm(self.target - tip))
