"""Which targets a camera can see: in the image, and not hidden behind the arm or an obstacle.

``visible_targets(scene, viewpoint)`` answers for one viewpoint; ``hidden_mask(scene,
pans, tilts)`` for a pan x tilt grid (what ``scenes/occluded.toml``'s comment quotes).
A target is visible when its centre projects inside the image and at least one of five
rays from the camera eye reaches the sphere's camera-facing surface (its centre and four
points 0.7 radius off-centre) without hitting a colliding body: the colliding obstacles
and the arm at its home pose (its stock URDF's collision shapes). Hidden thus means hidden
entirely. The arm moves during an episode, so this is the view at the start of one.

A target region is seen through its extreme points (``TargetRegion.extreme_points``: a
box's corners, a disc's centre and rim, a segment's ends and middle), each a column of its
own named ``region[i]`` (``visibility_points``): a region every point of which is seen from
a view is seen whole from it, as far as a ray cast can tell.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from vpopt.scene.config import SceneConfig
from vpopt.scene.occlusion import Occlusion, visibility_points
from vpopt.scene.projection import in_image
from vpopt.scene.viewpoint import Viewpoint

__all__ = ["Occlusion", "hidden_mask", "in_image", "obstacle_hidden_mask", "region_grid",
           "region_report", "visibility_points", "visible_targets"]

def visible_targets(scene: SceneConfig, viewpoint: Viewpoint) -> tuple[bool, ...]:
    """For each of the scene's targets (index order): can ``viewpoint`` see it?"""
    with Occlusion(scene) as occlusion:
        return tuple(bool(v) for v in occlusion.visible_many([viewpoint])[0])


def hidden_mask(scene: SceneConfig, pans: Sequence[float], tilts: Sequence[float],
                radius: float | None = None) -> np.ndarray:
    """``(len(tilts), len(pans), n_targets)`` bools: True where the target is hidden.

    ``radius`` defaults to the lower end of the scene's camera region radius."""
    r = scene.camera_region.radius[0] if radius is None else radius
    views = [Viewpoint(p, t, r) for t in tilts for p in pans]
    with Occlusion(scene) as occlusion:
        seen = occlusion.visible_many(views)
    return ~seen.reshape(len(tilts), len(pans), -1)


def obstacle_hidden_mask(scene: SceneConfig, pans: Sequence[float], tilts: Sequence[float],
                         radius: float | None = None) -> np.ndarray:
    """:func:`hidden_mask` counting only what the obstacles hide: a target the arm alone
    already hides (the same scene without obstacles) is not counted."""
    bare = dataclasses.replace(scene, obstacles=())
    return (hidden_mask(scene, pans, tilts, radius)
            & ~hidden_mask(bare, pans, tilts, radius))


def region_grid(scene: SceneConfig, pan_step: float = 5.0,
                tilt_step: float = 2.5) -> tuple[list[float], list[float]]:
    """Pans and tilts every ``pan_step`` x ``tilt_step`` degrees over the camera region."""
    (p0, p1), (t0, t1) = scene.camera_region.pan, scene.camera_region.tilt
    pans = list(np.arange(p0, p1 - 1e-9 if p1 - p0 >= 360 else p1 + 1e-9, pan_step))
    return [float(p) for p in pans], [float(t) for t in np.arange(t0, t1 + 1e-9, tilt_step)]


def _runs(row: np.ndarray, pans: Sequence[float]) -> str:
    """The contiguous runs of True in one tilt row, as pan ranges: ``155, 200-205``."""
    runs, start = [], None
    for i, hit in enumerate([*row, False]):
        if hit and start is None:
            start = i
        elif not hit and start is not None:
            lo, hi = pans[start], pans[i - 1]
            runs.append(f"{lo:g}" if lo == hi else f"{lo:g}-{hi:g}")
            start = None
    return ", ".join(runs)


def _rows(hit: np.ndarray, pans: Sequence[float], tilts: Sequence[float]) -> list[str]:
    """Per tilt row with any hit: its pan runs, e.g. ``tilt 20: pan 235-305``."""
    return [f"tilt {tilts[j]:g}: pan {_runs(row, pans)}" for j, row in enumerate(hit) if row.any()]


def region_report(scene: SceneConfig, pan_step: float = 5.0, tilt_step: float = 2.5,
                  with_arm: bool = False) -> list[str]:
    """What ``python -m vpopt.scene.visibility`` prints: for each number of targets the
    obstacles hide (``with_arm``: the obstacles and the arm), how many grid views, their
    share of the region's area (views weighted by cos(tilt), the area a grid cell covers
    on the sphere), which targets, and the pan extent at each tilt."""
    pans, tilts = region_grid(scene, pan_step, tilt_step)
    mask = (hidden_mask if with_arm else obstacle_hidden_mask)(scene, pans, tilts)
    area = np.cos(np.radians(tilts))[:, None] * np.ones(len(pans))
    what = "by the arm at home and the obstacles" if with_arm else \
        "by obstacles beyond what the arm alone hides"
    lines = [f"a {pan_step:g} x {tilt_step:g} degree grid over the camera region, "
             f"{mask.shape[0] * mask.shape[1]} views; targets hidden {what}:"]
    counts = mask.sum(axis=2)
    for k in range(1, mask.shape[2] + 1):
        hit = counts == k
        if not hit.any():
            lines.append(f"{k} hidden: no views")
            continue
        names = [n for n, _ in visibility_points(scene)]
        which = sorted({" + ".join(n for n, h in zip(names, mask[t, p], strict=True)
                                   if h) for t, p in np.argwhere(hit)})
        share = 100 * (area * hit).sum() / area.sum()
        lines.append(f"{k} hidden: {int(hit.sum())} views, {share:.1f}% of the region's area "
                     f"({'; '.join(which)}): " + ", ".join(_rows(hit, pans, tilts)))
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m vpopt.scene.visibility SCENE``: where the scene's obstacles hide targets."""
    import argparse

    from vpopt.scene.files import load_scene

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("scene", help="a scene file or a shipped scene's name")
    parser.add_argument("--with-arm", action="store_true",
                        help="count what the arm at its home pose hides too")
    args = parser.parse_args(argv)
    report = region_report(load_scene(args.scene), with_arm=args.with_arm)
    print(f"{args.scene}: " + "\n  ".join(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
