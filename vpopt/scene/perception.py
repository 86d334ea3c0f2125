"""What a view can convey of where the target is, by geometry alone: a pixel-limited oracle.

A perception known truth (``scenes/perception-*.toml``) says that one view cannot convey
the target's position as well as another although the ray cast sees every target from
both. This module turns that into a number in reward units before any training, by a
model of the best observer a view allows:

1. the target's centre projects to the image at ``u(x)`` (pinhole, pixels, :func:`project`);
2. the observer sees only ``u(x)`` to within a pixel: every point ``s`` of the region with
   ``|u(s) - u(x)| <= pixel / 2`` on both image axes looks the same (a dense uniform sample
   of the region, ``samples`` points, stands for the region);
3. it guesses the mean of those points, and steps straight at the guess as the oracle
   steps at the truth (knowing its own tip exactly), scored by the true reward
   ``-||x - x_tip||`` per frame.

``pixel_limited_totals`` gives, per target, ``(oracle total, pixel-limited total)``; their
mean difference is what the view's geometry costs a perfect perceiver of image position.
It ignores the sphere's size in the image (a cue the agent may use) and the agent's own
imperfection (it is far from the oracle), so it is an upper bound on what the view can
cost an agent that reads position from where the target is drawn, not a prediction of
the agent's score. Deterministic in its arguments.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from vpopt.scene.config import SceneConfig
from vpopt.scene.env import ReachEnv
from vpopt.scene.projection import camera_frame
from vpopt.scene.viewpoint import Viewpoint


def project(points: np.ndarray, viewpoint: Viewpoint, scene: SceneConfig) -> np.ndarray:
    """Image coordinates ``(n, 2)`` in pixels (origin at the centre, right and up) of
    world points ``(n, 3)`` seen from ``viewpoint`` at the scene's fov and image size."""
    eye = viewpoint.eye(scene.look_at)
    right, up, forward = camera_frame(eye, scene.look_at, viewpoint.up_vector())
    d = np.asarray(points, float).reshape(-1, 3) - eye
    depth = d @ forward
    scale = scene.image_size / 2.0 / math.tan(math.radians(scene.fov) / 2.0)
    return np.stack([d @ right, d @ up], axis=1) * (scale / depth)[:, None]


def region_sample(scene: SceneConfig, samples: int, seed: int = 0) -> np.ndarray:
    """``samples`` points spread over the scene's regions in proportion to their count
    (round-robin, as the scene's draws are), ``(samples, 3)``."""
    rng = np.random.default_rng(seed)
    regions = scene.target_regions
    return np.vstack([regions[i].sample(rng, len(range(i, samples, len(regions))))
                      for i in range(len(regions))])


def pixel_guesses(targets: np.ndarray, viewpoint: Viewpoint, scene: SceneConfig,
                  pixel: float = 1.0, samples: int = 20_000) -> np.ndarray:
    """Each target's guess ``(n, 3)``: the mean of the region's points that project
    within ``pixel / 2`` of it on both image axes (the target itself if none does)."""
    cloud = region_sample(scene, samples)
    u_cloud = project(cloud, viewpoint, scene)
    guesses = np.empty((len(targets), 3))
    for i, (target, u) in enumerate(zip(targets, project(targets, viewpoint, scene),
                                        strict=True)):
        alike = np.all(np.abs(u_cloud - u) <= pixel / 2.0, axis=1)
        guesses[i] = cloud[alike].mean(axis=0) if alike.any() else target
    return guesses


def _total(env: ReachEnv, target: np.ndarray, aim: np.ndarray) -> float:
    env.start_episode(target)
    total = 0.0
    for _ in range(env.config.episode_frames):
        env.apply(np.clip(aim - env.tip, -env.config.max_step, env.config.max_step))
        total += env.reward()
    return total


def pixel_limited_totals(scene: SceneConfig, viewpoint: Viewpoint,
                         targets: Sequence[np.ndarray], pixel: float = 1.0,
                         samples: int = 20_000) -> np.ndarray:
    """``(n, 2)``: each target's oracle total and pixel-limited total (module doc)."""
    targets = np.asarray(targets, float).reshape(-1, 3)
    guesses = pixel_guesses(targets, viewpoint, scene, pixel, samples)
    with ReachEnv(viewpoint, scene) as env:
        return np.array([[_total(env, t, t), _total(env, t, g)]
                         for t, g in zip(targets, guesses, strict=True)])


def geometry_cost(scene: SceneConfig, viewpoint: Viewpoint, targets: Sequence[np.ndarray],
                  pixel: float = 1.0) -> float:
    """Mean reward a pixel-exact observer loses at this view (oracle minus pixel-limited
    total, reward units, >= 0 up to the oracle's own clipping)."""
    totals = pixel_limited_totals(scene, viewpoint, targets, pixel)
    return float(np.mean(totals[:, 0] - totals[:, 1]))


def geometry_map(scene: SceneConfig, pans: Sequence[float], tilts: Sequence[float],
                 targets: Sequence[np.ndarray], pixel: float = 1.0,
                 radius: float | None = None) -> np.ndarray:
    """:func:`geometry_cost` at every view of a pan x tilt grid, ``(len(tilts),
    len(pans))``: where on the sphere a view's geometry hides the target's position. The
    oracle's totals are the same at every view, so they are computed once."""
    r = scene.camera_region.radius[0] if radius is None else radius
    targets = np.asarray(targets, float).reshape(-1, 3)
    out = np.empty((len(tilts), len(pans)))
    with ReachEnv(Viewpoint(0.0, 45.0, r), scene) as env:
        oracle = np.array([_total(env, t, t) for t in targets])
        for j, tilt in enumerate(tilts):
            for i, pan in enumerate(pans):
                guesses = pixel_guesses(targets, Viewpoint(pan, tilt, r), scene, pixel)
                limited = [_total(env, t, g) for t, g in zip(targets, guesses, strict=True)]
                out[j, i] = float(np.mean(oracle - limited))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m vpopt.scene.perception SCENE``: where the geometry hides the target's
    position (the pixel-limited oracle's loss over the camera region, reward units)."""
    import argparse

    from vpopt.scene.files import load_scene
    from vpopt.scene.task import episode_targets
    from vpopt.scene.visibility import region_grid

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("scene", help="a scene file with target regions, or a shipped name")
    parser.add_argument("--pan-step", type=float, default=10.0)
    parser.add_argument("--tilt-step", type=float, default=5.0)
    parser.add_argument("--above", type=float, default=0.5,
                        help="list the views that lose more than this (reward units)")
    args = parser.parse_args(argv)
    scene = load_scene(args.scene)
    if not scene.has_regions:
        raise SystemExit(f"{args.scene}: no target regions; a named target's position is "
                         "fixed, so the geometry hides nothing but occlusion (vpopt.scene."
                         "visibility)")
    pans, tilts = region_grid(scene, args.pan_step, args.tilt_step)
    cost = geometry_map(scene, pans, tilts, episode_targets(scene, 0).evaluation)
    print(f"{args.scene}: the pixel-limited oracle's loss, {len(pans)} x {len(tilts)} views; "
          f"max {cost.max():.2f} at pan {pans[int(cost.argmax() % len(pans))]:g}, tilt "
          f"{tilts[int(cost.argmax() // len(pans))]:g}; views losing > {args.above:g}:")
    for j, tilt in enumerate(tilts):
        hit = [f"{pans[i]:g} ({cost[j, i]:.1f})" for i in range(len(pans))
               if cost[j, i] > args.above]
        if hit:
            print(f"  tilt {tilt:g}: pan " + ", ".join(hit))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
