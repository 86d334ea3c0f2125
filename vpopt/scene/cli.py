"""``vpopt render``: one viewpoint's image, or the paper's six as a labelled contact sheet."""

from __future__ import annotations

import argparse

from vpopt.cli import positive_int
from vpopt.scene.config import SITES, SceneConfig
from vpopt.scene.viewpoint import DEFAULT_RADIUS, PAPER_GRID, Viewpoint


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--theta", type=float, help="pan angle in degrees (periodic)")
    parser.add_argument("--phi", type=float, help="tilt above the table in degrees, (0, 90]")
    parser.add_argument("--radius", type=float, default=DEFAULT_RADIUS,
                        help="camera distance from the look-at point, metres (default %(default)s)")
    parser.add_argument("--paper-grid", action="store_true",
                        help="render the paper's six viewpoints (Table I) as a contact sheet")
    parser.add_argument("--size", type=positive_int, default=64,
                        help="image side in pixels (the agent sees 64; use 256 to look)")
    parser.add_argument("--corner", default="far_left", choices=sorted(SITES),
                        help="which corner the target sits on")
    parser.add_argument("--visual-detail", default="simplified", choices=("stock", "simplified"),
                        help="stock meshes or primitive links")
    parser.add_argument("-o", "--output", required=True, help="PNG path to write")


def run(args: argparse.Namespace) -> int:
    from vpopt.scene.contact_sheet import render_views, save_contact_sheet, save_image

    config = SceneConfig(visual_detail=args.visual_detail)
    if args.paper_grid:
        views = [Viewpoint(t, p, args.radius) for _, t, p in PAPER_GRID]
        labels = [f"({k}) theta={t:g}, phi={p:g}" for k, t, p in PAPER_GRID]
        images = render_views(views, config, args.size, args.corner)
        title = f"vpopt scene, {args.visual_detail} detail, {args.size}x{args.size}"
        path = save_contact_sheet(images, labels, args.output, title=title)
    else:
        if args.theta is None or args.phi is None:
            raise ValueError("give --theta and --phi, or --paper-grid")
        view = Viewpoint(args.theta, args.phi, args.radius)
        path = save_image(render_views([view], config, args.size, args.corner)[0], args.output)
    print(f"wrote {path}")
    return 0
