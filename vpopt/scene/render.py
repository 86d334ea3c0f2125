"""``TinyRenderer``: PyBullet's software renderer drawing batches of scene states.

A DIRECT-mode client holds a copy of the scene's visual bodies (table or floor,
obstacles, the arm, the target sphere). For each :class:`~vpopt.scene.interfaces.
SceneState` it sets the arm's joints and the target's position and renders, with the
camera's matrices computed once per batch. So the envs of a population share one
renderer and do only IK and rewards themselves.

Lanes, and why: PyBullet's TinyRenderer alternates between two rasterisations on
successive ``getCameraImage`` calls of one client (measured with pybullet 3.2.7: the same
state drawn twice in a row differs, in about one frame in several hundred, by one
intensity level at one pixel; a 1x1 draw flips it too, another client does not). So
an image depends on its state, its camera and the parity of the draws its client made
before. Committed runs were rendered by one client per env, and to keep their images bit
for bit a renderer has ``lanes`` clients: state ``i`` of a batch is drawn by lane
``i % lanes``, so an evaluator with one lane per env draws exactly what each env's own
client drew before. A fresh renderer given the same calls in the same order returns the
same bytes.

:func:`build_static` builds the scene's fixed bodies into any ``Simulator``; the
visibility checks use it too, with collision shapes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vpopt.scene.config import SceneConfig
from vpopt.scene.interfaces import Camera, Renderer, SceneState
from vpopt.scene.parts import Obstacle
from vpopt.scene.robot import load_arm, robot_spec
from vpopt.scene.sim import Simulator, quaternion_from_rpy
from vpopt.scene.task import TARGET_RGBA, make_task

TABLE_RGBA = (0.82, 0.74, 0.6, 1.0)
#: Table top (z = 0 is the robot's base and the table surface), in the base frame; the legs
#: reach down to ``FLOOR_Z``.
TABLE_HALF = (0.6, 0.65, 0.025)
TABLE_CENTRE = (0.35, 0.0, -0.025)
FLOOR_Z = -0.75
#: ``surface = "floor"``: a 3 m square slab whose top is z = 0.
FLOOR_HALF = (1.5, 1.5, 0.01)
FLOOR_RGBA = (0.7, 0.7, 0.68, 1.0)


def _build_table(sim: Simulator) -> None:
    # Boxes, not table.urdf and the textured plane: same look, a fraction of the triangles.
    # No floor: TinyRenderer pays per covered pixel, and a floor filling the background
    # cost a third of the frame rate (measured: 1,490 vs 946 frames/s at 64x64).
    sim.create_box("table", TABLE_HALF, TABLE_CENTRE, TABLE_RGBA)
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        x = TABLE_CENTRE[0] + sx * (TABLE_HALF[0] - 0.05)
        y = sy * (TABLE_HALF[1] - 0.05)
        sim.create_box(f"leg{i}", (0.03, 0.03, -FLOOR_Z / 2), (x, y, FLOOR_Z / 2), TABLE_RGBA)


def build_obstacle(sim: Simulator, obstacle: Obstacle, visual: bool = True) -> None:
    """One obstacle as body ``obstacle:<name>``: drawn if ``visual``, with a collision
    shape if it collides."""
    rgba = obstacle.rgba if visual else None
    orientation = quaternion_from_rpy(obstacle.rpy)
    name = f"obstacle:{obstacle.name}"
    if obstacle.shape == "box":
        sim.create_box(name, [s / 2.0 for s in obstacle.size], obstacle.position, rgba,
                       orientation, collides=obstacle.collides)
    else:
        diameter, height = obstacle.size
        sim.create_cylinder(name, diameter / 2.0, height, obstacle.position, rgba,
                            orientation, collides=obstacle.collides)


def build_static(sim: Simulator, config: SceneConfig) -> None:
    """The table (or floor); the obstacles are built after the arm (:func:`build_scene`)."""
    if config.surface == "table":
        _build_table(sim)
    else:
        sim.create_box("floor", FLOOR_HALF, (0.0, 0.0, -FLOOR_HALF[2]), FLOOR_RGBA)


def build_scene(sim: Simulator, config: SceneConfig) -> None:
    """Every visual body of the scene, in the order the paper's scene was always built
    (table, legs, arm, target), obstacles last: body order is part of what is drawn."""
    with sim.no_rendering():
        build_static(sim, config)
        load_arm(sim, robot_spec(config), config.visual_detail)
        first = make_task(config).target
        sim.create_sphere("target", config.target_diameter / 2.0, first, TARGET_RGBA)
        for obstacle in config.obstacles:
            build_obstacle(sim, obstacle)


class TinyRenderer(Renderer):
    """``ER_TINY_RENDERER`` in DIRECT mode, ``lanes`` clients (see the module doc); a
    lane's client is built at its first draw."""

    def __init__(self, config: SceneConfig, lanes: int = 1) -> None:
        if lanes < 1:
            raise ValueError(f"a renderer needs at least one lane, got {lanes}")
        self.config = config
        self._lanes: list[Simulator | None] = [None] * lanes
        self._targets: list[tuple[float, ...] | None] = [None] * lanes  # last drawn, per lane

    @property
    def lanes(self) -> int:
        return len(self._lanes)

    def _lane(self, i: int) -> Simulator:
        sim = self._lanes[i]
        if sim is None:
            sim = self._lanes[i] = Simulator()
            build_scene(sim, self.config)
        return sim

    def render_batch(self, states: Sequence[SceneState], camera: Camera) -> np.ndarray:
        out = np.empty((len(states), 3, camera.size, camera.size), np.uint8)
        matrices = None
        for i, state in enumerate(states):
            lane = i % len(self._lanes)
            sim = self._lane(lane)
            if matrices is None:  # the same in every client: compute once per batch
                matrices = sim.camera_matrices(camera.eye, camera.look_at, camera.up,
                                               camera.fov, camera.near, camera.far)
            sim.set_joint_angles_at_once("robot", state.joints)
            if state.target != self._targets[lane]:  # it stays put for a whole episode
                sim.set_base_position("target", state.target)
                self._targets[lane] = state.target
            out[i] = sim.render_with(matrices, camera.size)
        return out

    def close(self) -> None:
        for sim in self._lanes:
            if sim is not None:
                sim.close()


def make_renderer(config: SceneConfig, lanes: int = 1) -> TinyRenderer:
    """The scene's renderer (the factory ``ReachEnv`` and the evaluators use)."""
    return TinyRenderer(config, lanes)
