"""The PyBullet reaching scene: simulator wrapper, robot, task, env, and the camera."""

from __future__ import annotations

from vpopt.scene.config import CORNERS, SceneConfig
from vpopt.scene.viewpoint import PAPER_GRID, Viewpoint, paper_viewpoints

__all__ = ["CORNERS", "PAPER_GRID", "SceneConfig", "Viewpoint", "paper_viewpoints"]
