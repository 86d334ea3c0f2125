"""Labelled images of several viewpoints side by side (like the paper's Fig. 6)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from vpopt.scene.config import SceneConfig
from vpopt.scene.env import ReachEnv
from vpopt.scene.viewpoint import Viewpoint


def render_views(viewpoints: Sequence[Viewpoint], config: SceneConfig, size: int,
                 target: int | str | None = None) -> list[np.ndarray]:
    """One ``(size, size, 3)`` uint8 image per viewpoint, all of the same scene state: the
    arm at home and the target at ``target`` (an index or a name; default the first). A
    region's point is drawn from seed 0: the same picture every time."""
    with ReachEnv(viewpoints[0], config, seed=0) as env:
        env.reset(0 if target is None else target)
        out = []
        for vp in viewpoints:
            env.set_viewpoint(vp)
            out.append(env.render(size).transpose(1, 2, 0))
    return out


def render_all_targets(viewpoints: Sequence[Viewpoint], config: SceneConfig,
                       size: int) -> list[np.ndarray]:
    """Like :func:`render_views` with every target drawn at once: each target is rendered
    alone and its pixels (where it changes the image, so only what is visible) laid over
    the image without a target (a target region's extreme points stand for it). The arm
    is at home."""
    out = []
    with ReachEnv(viewpoints[0], config) as env:
        env.start_episode(0)
        home = env.state()
        away = dataclasses.replace(home, target=(9.0, 9.0, -9.0))  # out of every view
        places = [pos for _, pos in env.task.targets] + [  # a region by its extreme points
            p for region in config.target_regions for p in region.extreme_points()]
        states = [away] + [dataclasses.replace(home, target=tuple(float(v) for v in pos))
                           for pos in places]
        for vp in viewpoints:
            env.set_viewpoint(vp)
            images = env.renderer.render_batch(states, env.camera(size))
            # TinyRenderer's draws alternate by one level at a few pixels: a one-level
            # difference is not a target
            sheet = images[0].copy()
            for image in images[1:]:
                drawn = (np.abs(image.astype(int) - images[0]).max(axis=0) > 1)
                sheet[:, drawn] = image[:, drawn]
            out.append(sheet.transpose(1, 2, 0))
    return out


def save_image(image: np.ndarray, path: str | Path) -> Path:
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(path)
    return path


def save_contact_sheet(images: Sequence[np.ndarray], labels: Sequence[str], path: str | Path,
                       columns: int = 3, title: str = "") -> Path:
    """A matplotlib grid of the images with a label under each, saved as PNG (or SVG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = -(-len(images) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3.2 * columns, 3.4 * rows), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, image, label in zip(axes.flat, images, labels, strict=True):
        ax.imshow(image, interpolation="nearest")
        ax.set_title(label, fontsize=10)
    if title:
        fig.suptitle(title, fontsize=11)
    # leave the title its own band: two-line labels ran into it
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / (3.4 * rows)) if title else None)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
