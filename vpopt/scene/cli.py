"""``vpopt render``: one viewpoint's image, or a labelled contact sheet of several.

``--paper-grid`` draws the paper's six viewpoints (Table I); ``--grid PANSxTILTS`` draws a
pan x tilt grid over the scene's allowed camera region. ``--scene`` takes a scene file or
a shipped scene's name (``scenes/*.toml``; default: the paper's scene). ``--target all``
draws every target at once (each rendered alone and laid over the others), to see which
a view hides.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np

from vpopt.config import positive_int
from vpopt.scene.config import VISUAL_DETAILS, SceneConfig
from vpopt.scene.viewpoint import DEFAULT_RADIUS, PAPER_GRID, Viewpoint


def grid_shape(text: str) -> tuple[int, int]:
    """An ``argparse`` type: ``6x3`` -> ``(6, 3)`` pans by tilts."""
    try:
        pans, tilts = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be PANSxTILTS such as 6x3, got {text!r}") from None
    if pans < 1 or tilts < 1:
        raise argparse.ArgumentTypeError(f"must be PANSxTILTS with both >= 1, got {text!r}")
    return pans, tilts


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", help="scene file or shipped scene name (scenes/*.toml; "
                        "default: the paper's scene)")
    parser.add_argument("--theta", type=float, help="pan angle in degrees (periodic)")
    parser.add_argument("--phi", type=float, help="tilt above the table in degrees, (0, 90]")
    parser.add_argument("--radius", type=float, default=None,
                        help="camera distance from the look-at point, metres (default: the "
                        f"scene's, {DEFAULT_RADIUS} for the paper's)")
    parser.add_argument("--paper-grid", action="store_true",
                        help="render the paper's six viewpoints (Table I) as a contact sheet")
    parser.add_argument("--grid", type=grid_shape, metavar="PANSxTILTS",
                        help="render a pan x tilt grid over the scene's camera region, e.g. 6x3")
    parser.add_argument("--pan", type=float, nargs=2, metavar=("LOW", "HIGH"),
                        help="with --grid: this pan range instead of the region's")
    parser.add_argument("--tilt", type=float, nargs=2, metavar=("LOW", "HIGH"),
                        help="with --grid: this tilt range instead of the region's")
    parser.add_argument("--label-hidden", action="store_true",
                        help="add to each label the targets the view cannot see "
                        "(vpopt.scene.visibility: ray casts past the arm and obstacles)")
    parser.add_argument("--size", type=positive_int, default=64,
                        help="image side in pixels (the agent sees 64; use 256 to look)")
    parser.add_argument("--target", "--corner", dest="target", default=None,
                        help="which target to show: a name, an index, or 'all' (default: "
                        "far_left if the scene has it, else the first)")
    parser.add_argument("--visual-detail", default=None, choices=VISUAL_DETAILS,
                        help="stock meshes or primitive links (default: the scene's)")
    parser.add_argument("-o", "--output", required=True, help="PNG path to write")


def _scene(args: argparse.Namespace) -> SceneConfig:
    import dataclasses

    if args.scene:
        from vpopt.scene.files import load_scene

        scene = load_scene(args.scene)
    else:
        scene = SceneConfig()
    if args.visual_detail:
        scene = dataclasses.replace(scene, visual_detail=args.visual_detail)
    return scene


def _target(scene: SceneConfig, text: str | None) -> int | str:
    if text is None:
        return "far_left" if "far_left" in scene.target_names else 0
    if text == "all" or not text.isdigit():
        return text if text == "all" else scene.target_names[scene.target_index(text)]
    if int(text) >= scene.n_targets:
        raise ValueError(f"--target {text}: the scene has {scene.n_targets} targets")
    return int(text)


def _images(views: Sequence[Viewpoint], scene: SceneConfig, size: int,
            target: int | str) -> list[np.ndarray]:
    from vpopt.scene.contact_sheet import render_all_targets, render_views

    if target == "all":
        return render_all_targets(views, scene, size)
    return render_views(views, scene, size, target)


def _grid_views(scene: SceneConfig, args: argparse.Namespace, radius: float
                ) -> list[Viewpoint]:
    import dataclasses

    region = scene.camera_region
    if args.pan or args.tilt:
        region = dataclasses.replace(region, pan=tuple(args.pan or region.pan),
                                     tilt=tuple(args.tilt or region.tilt))
    pans, tilts = region.grid(*args.grid)
    return [Viewpoint(p, t, radius) for t in reversed(tilts) for p in pans]


def _labels(views: Sequence[Viewpoint], scene: SceneConfig, hidden: bool) -> list[str]:
    labels = [f"theta={vp.theta:g}, phi={vp.phi:g}" for vp in views]
    if not hidden:
        return labels
    from vpopt.scene.visibility import Occlusion

    with Occlusion(scene) as occlusion:
        seen = occlusion.visible_many(views)
        names = [n for n, _ in occlusion.targets]  # a region's points: region[i]
    return [f"{label}\nhidden: " + (", ".join(n for n, v in zip(names, row, strict=True)
                                              if not v) or "none")
            for label, row in zip(labels, seen, strict=True)]


def run(args: argparse.Namespace) -> int:
    from vpopt.scene.contact_sheet import save_contact_sheet, save_image

    scene = _scene(args)
    target = _target(scene, args.target)
    radius = args.radius if args.radius is not None else scene.camera_region.radius[0]
    name = args.scene or "paper"
    if args.paper_grid and args.grid:
        raise ValueError("give --paper-grid or --grid, not both")
    if args.paper_grid or args.grid:
        if args.paper_grid:
            views = [Viewpoint(t, p, radius) for _, t, p in PAPER_GRID]
            labels = [f"({k}) {label}" for (k, _, _), label in
                      zip(PAPER_GRID, _labels(views, scene, args.label_hidden), strict=True)]
            columns = 3
        else:
            views = _grid_views(scene, args, radius)
            labels = _labels(views, scene, args.label_hidden)
            columns = args.grid[0]
        images = _images(views, scene, args.size, target)
        title = (f"vpopt scene {name}, {scene.visual_detail} detail, {args.size}x{args.size}, "
                 f"target {target}")
        path = save_contact_sheet(images, labels, args.output, columns=columns, title=title)
    else:
        if args.theta is None or args.phi is None:
            raise ValueError("give --theta and --phi, --paper-grid, or --grid")
        view = Viewpoint(args.theta, args.phi, radius)
        path = save_image(_images([view], scene, args.size, target)[0], args.output)
    print(f"wrote {path}")
    return 0
