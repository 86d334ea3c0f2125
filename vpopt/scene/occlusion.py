"""The ray-cast occlusion model: a collision-only copy of the scene, and the points it tries.

Split from :mod:`vpopt.scene.visibility` (which maps it over a grid of views and has the
command line) so that the load-time checks (:mod:`vpopt.scene.validate`) can cast rays
without importing the scene-file loader back. The rule is visibility's module doc.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from vpopt.scene.config import SceneConfig
from vpopt.scene.projection import camera_frame, in_image
from vpopt.scene.render import build_obstacle
from vpopt.scene.robot import load_arm, robot_spec
from vpopt.scene.sim import Simulator
from vpopt.scene.task import named_targets
from vpopt.scene.viewpoint import Viewpoint

#: Off-centre sample points, as fractions of the radius along the view's right and up.
_OFFSETS = ((0.0, 0.0), (0.7, 0.0), (-0.7, 0.0), (0.0, 0.7), (0.0, -0.7))


def visibility_points(scene: SceneConfig) -> tuple[tuple[str, np.ndarray], ...]:
    """The points a ray cast tries: each named target's centre, then each region's
    extreme points, ``(name, centre)`` with ``region[i]`` names (the module doc)."""
    named = tuple((t.name, np.array(t.position, float)) for t in named_targets(scene))
    return named + tuple((f"{r.name}[{i}]", p) for r in scene.target_regions
                         for i, p in enumerate(r.extreme_points()))


class Occlusion:
    """A collision-only copy of the scene for ray casts (see the module doc)."""

    def __init__(self, scene: SceneConfig) -> None:
        self.scene = scene
        self.targets = visibility_points(scene)
        self.radius = scene.target_diameter / 2.0
        self.sim = Simulator()
        load_arm(self.sim, robot_spec(scene), "stock")  # at home: collision shapes kept
        for obstacle in scene.obstacles:
            if obstacle.collides:
                build_obstacle(self.sim, obstacle, visual=False)

    def close(self) -> None:
        self.sim.close()

    def __enter__(self) -> Occlusion:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _rays(self, eye: np.ndarray, centre: np.ndarray) -> np.ndarray:
        """End points of the rays to one target, ``(5, 3)``, 1 mm short of its surface."""
        forward = (centre - eye) / np.linalg.norm(centre - eye)
        # any up not along the ray will do: the points only have to span the sphere's disc
        up = (0.0, 0.0, 1.0) if abs(forward[2]) < 0.99 else (1.0, 0.0, 0.0)
        right, up, forward = camera_frame(eye, centre, up)
        ends = []
        for a, b in _OFFSETS:
            depth = self.radius * math.sqrt(1.0 - a * a - b * b) + 1e-3
            ends.append(centre + self.radius * (a * right + b * up) - depth * forward)
        return np.array(ends)

    def visible_many(self, viewpoints: Sequence[Viewpoint]) -> np.ndarray:
        """``(len(viewpoints), n_targets)`` bools: which targets each viewpoint sees."""
        n = len(self.targets)
        starts, ends, framed = [], [], np.zeros((len(viewpoints), n), bool)
        for v, vp in enumerate(viewpoints):
            eye = vp.eye(self.scene.look_at)
            for k, (_, centre) in enumerate(self.targets):
                framed[v, k] = in_image(centre, vp, self.scene)
                rays = self._rays(eye, centre)
                starts.append(np.repeat(eye[None], len(rays), axis=0))
                ends.append(rays)
        if not viewpoints:
            return framed
        hits = self.sim.ray_hits(np.concatenate(starts), np.concatenate(ends))
        clear = np.array([h is None for h in hits]).reshape(len(viewpoints), n, len(_OFFSETS))
        return framed & clear.any(axis=2)
