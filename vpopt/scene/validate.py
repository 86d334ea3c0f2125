"""The checks a scene must pass before anything runs on it (those that need the simulator).

:func:`check_scene` raises one ``ValueError`` naming the field and the value for the
first problem it finds:

- the robot's URDF cannot be loaded, its tip link is not one of its links, or the home
  pose has the wrong number of joints;
- a target is unreachable: from the home pose, stepping straight at it (the oracle, at
  most ``REACH_FRAMES`` frames of ``max_step``), the tip stays more than ``REACH_TOLERANCE``
  away (the error is in the message);
- a target is outside the image from every allowed viewpoint (checked on a grid over the
  camera region: ``VIEW_GRID`` pans x tilts, at both ends of the radius range);
- an obstacle intersects the arm at its home pose (by more than ``CONTACT_TOLERANCE``;
  every obstacle is checked, visual-only ones too, against the stock URDF's collision
  shapes; an arm whose URDF has none cannot be checked);
- a target region (:mod:`vpopt.scene.regions`) has an extreme point out of reach (the
  message names the point, how close the oracle gets and how far from the base the tip
  got), or the sphere at some point of it sinks into the table (the floor) or a colliding
  obstacle (its extreme points and ``REGION_SAMPLES`` draws are tried).

A region that no allowed viewpoint sees at all (every extreme point hidden or outside
the image, on the ``VIEW_GRID``) is not an error but gets a ``UserWarning`` naming it.

:func:`vpopt.scene.files.load_scene` calls it and prefixes the file's name. A scene that
passes can still be a poor one (a target the arm hides from most views): see
:mod:`vpopt.scene.visibility`.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from vpopt.scene.config import SceneConfig
from vpopt.scene.projection import in_image
from vpopt.scene.render import build_obstacle
from vpopt.scene.robot import ArmRobot, load_arm, robot_spec
from vpopt.scene.sim import Simulator
from vpopt.scene.task import make_task
from vpopt.scene.viewpoint import Viewpoint

REACH_TOLERANCE = 0.01
REACH_FRAMES = 100
CONTACT_TOLERANCE = 1e-3
VIEW_GRID = (24, 8)
REGION_SAMPLES = 64


def _fmt(values) -> str:
    return "[" + ", ".join(f"{v:g}" for v in values) + "]"


def check_robot(scene: SceneConfig) -> None:
    """The URDF loads, names the tip link, and has as many movable joints as ``home``."""
    spec = robot_spec(scene)
    with Simulator() as sim:
        try:
            load_arm(sim, spec, "stock")
        except ValueError as exc:
            text = str(exc)
            if text.startswith(f"unknown link {spec.tip_link!r}"):
                links = text.split("links: ", 1)[-1]
                raise ValueError(f"robot.tip_link: {spec.tip_link!r} is not a link of "
                                 f"{spec.urdf}; its links: {links}") from None
            field = "robot.home_joints" if text.startswith("home_joints") else "robot"
            raise ValueError(f"{field}: {text}") from None


def reach_errors(scene: SceneConfig, points: np.ndarray | None = None) -> list[float]:
    """For each target (or each of ``points``), how close the oracle gets the tip
    (metres)."""
    return [e for e, _ in _reach(scene, points)]


def _reach(scene: SceneConfig, points: np.ndarray | None) -> list[tuple[float, float]]:
    """``(error, tip's distance from the base)`` for each target or point."""
    if points is None:
        points = [target for _, target in make_task(scene).targets]
    base = np.asarray(scene.robot_base_position or (0.0, 0.0, 0.0))
    out = []
    with Simulator() as sim:
        robot = ArmRobot(sim, robot_spec(scene), scene.visual_detail)
        for target in points:
            robot.reset()
            for _ in range(REACH_FRAMES):
                gap = target - robot.tip_position()
                if np.linalg.norm(gap) < 1e-3:
                    break
                robot.move_tip(np.clip(gap, -scene.max_step, scene.max_step))
            tip = robot.tip_position()
            out.append((float(np.linalg.norm(target - tip)), float(np.linalg.norm(tip - base))))
    return out


def _rotation(rpy_degrees) -> np.ndarray:
    """URDF's roll-pitch-yaw rotation: ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = (math.radians(v) for v in rpy_degrees)
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def obstacle_distance(obstacle, points: np.ndarray) -> np.ndarray:
    """Distance from each point ``(n, 3)`` to the obstacle's solid (0 inside), metres."""
    local = (np.asarray(points, float) - obstacle.position) @ _rotation(obstacle.rpy)
    if obstacle.shape == "box":
        out = np.maximum(np.abs(local) - np.asarray(obstacle.size) / 2.0, 0.0)
        return np.linalg.norm(out, axis=1)
    radial = np.maximum(np.linalg.norm(local[:, :2], axis=1) - obstacle.size[0] / 2.0, 0.0)
    axial = np.maximum(np.abs(local[:, 2]) - obstacle.size[1] / 2.0, 0.0)
    return np.hypot(radial, axial)


def check_regions(scene: SceneConfig) -> None:
    """Every region's extreme points are reachable; no sphere of it sinks into the table
    (floor) or a colliding obstacle; a region no allowed view sees is warned of."""
    from vpopt.scene.render import TABLE_CENTRE, TABLE_HALF

    radius = scene.target_diameter / 2.0
    rng = np.random.default_rng(0)
    for i, region in enumerate(scene.target_regions):
        where = f"target_regions[{i}] ({region.name})"
        corners = region.extreme_points()
        for point, (error, reached) in zip(corners, _reach(scene, corners), strict=True):
            if error > REACH_TOLERANCE:
                raise ValueError(f"{where}: its point {_fmt(point)} is out of reach: the tip "
                                 f"gets no closer than {error:.3f} m (limit {REACH_TOLERANCE} "
                                 f"m); toward it the arm reaches {reached:.3f} m from its base")
        points = np.vstack([corners, region.sample(rng, REGION_SAMPLES)])
        over = np.ones(len(points), bool) if scene.surface == "floor" else np.all(
            np.abs(points[:, :2] - TABLE_CENTRE[:2]) <= TABLE_HALF[:2], axis=1)
        low = points[over, 2].min() if over.any() else np.inf
        if low < radius - 1e-9:
            raise ValueError(f"{where}: sinks into the {scene.surface}: its lowest centre is at "
                             f"z = {low:g} m, and a sphere of radius {radius:g} m needs z >= "
                             f"{radius:g} (the {scene.surface} top is z = 0)")
        for obstacle in scene.obstacles:
            gap = obstacle_distance(obstacle, points)
            if obstacle.collides and gap.min() < radius:
                raise ValueError(f"{where}: sinks into obstacle {obstacle.name!r}: the sphere "
                                 f"at {_fmt(points[int(gap.argmin())])} overlaps it")
    _warn_unseen(scene)


def _warn_unseen(scene: SceneConfig) -> None:
    from vpopt.scene.occlusion import Occlusion

    region = scene.camera_region
    pans, tilts = region.grid(*VIEW_GRID)
    views = [Viewpoint(p, t, r) for p in pans for t in tilts for r in sorted(set(region.radius))]
    with Occlusion(scene) as occlusion:
        seen = occlusion.visible_many(views).any(axis=0)
    names = [n for n, _ in occlusion.targets]
    for r in scene.target_regions:
        if not any(s for n, s in zip(names, seen, strict=True) if n.startswith(f"{r.name}[")):
            warnings.warn(f"target region {r.name!r}: no allowed viewpoint sees any of its "
                          "extreme points (hidden or outside the image on a "
                          f"{VIEW_GRID[0]} x {VIEW_GRID[1]} grid over the camera region)",
                          stacklevel=2)


def check_targets(scene: SceneConfig) -> None:
    """Every target is reachable and in the image from some allowed viewpoint."""
    task = make_task(scene)
    for i, error in enumerate(reach_errors(scene)):
        name, position = task.targets[i]
        if error > REACH_TOLERANCE:
            raise ValueError(f"targets[{i}] ({name}) at {_fmt(position)}: unreachable: the "
                             f"tip gets no closer than {error:.3f} m (limit "
                             f"{REACH_TOLERANCE} m)")
    region = scene.camera_region
    pans, tilts = region.grid(*VIEW_GRID)
    views = [Viewpoint(p, t, r) for p in pans for t in tilts for r in sorted(set(region.radius))]
    for i, (name, position) in enumerate(task.targets):
        if not any(in_image(position, vp, scene) for vp in views):
            raise ValueError(
                f"targets[{i}] ({name}) at {_fmt(position)}: outside the image from every "
                f"allowed viewpoint (a {VIEW_GRID[0]} x {VIEW_GRID[1]} grid over "
                f"camera_region pan {_fmt(region.pan)}, tilt {_fmt(region.tilt)}, radius "
                f"{_fmt(region.radius)})")


def check_obstacles(scene: SceneConfig) -> None:
    """No obstacle overlaps the arm at its home pose."""
    if not scene.obstacles:
        return
    with Simulator() as sim:
        load_arm(sim, robot_spec(scene), "stock")
        for j, obstacle in enumerate(scene.obstacles):
            # a visual-only obstacle gets a collision shape here: only for this check
            build_obstacle(sim, dataclasses.replace(obstacle, collides=True), visual=False)
            depth = sim.penetration("robot", f"obstacle:{obstacle.name}")
            if depth > CONTACT_TOLERANCE:
                raise ValueError(f"obstacles[{j}] ({obstacle.name}) at "
                                 f"{_fmt(obstacle.position)}: intersects the robot at its "
                                 f"home pose (by {depth:.3f} m)")


def check_scene(scene: SceneConfig) -> None:
    """All of the module doc's checks, in that order."""
    check_robot(scene)
    check_obstacles(scene)
    check_targets(scene)
    check_regions(scene)
