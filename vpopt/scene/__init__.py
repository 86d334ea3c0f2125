"""The PyBullet reaching scene: simulator wrapper, robot, task, env, and the camera."""

from __future__ import annotations

from vpopt.scene.config import CORNERS, SHELF_CORNERS, SITES, SceneConfig
from vpopt.scene.viewpoint import PAPER_GRID, Viewpoint, paper_viewpoints

__all__ = ["CORNERS", "PAPER_GRID", "SHELF_CORNERS", "SITES", "SceneConfig", "Viewpoint",
           "paper_viewpoints"]
