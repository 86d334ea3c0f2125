"""Labelled images of several viewpoints side by side (like the paper's Fig. 6)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from vpopt.scene.config import SceneConfig
from vpopt.scene.env import ReachEnv
from vpopt.scene.viewpoint import Viewpoint


def render_views(viewpoints: Sequence[Viewpoint], config: SceneConfig, size: int,
                 corner: str | None = None) -> list[np.ndarray]:
    """One ``(size, size, 3)`` uint8 image per viewpoint, all of the same scene state."""
    with ReachEnv(viewpoints[0], config) as env:
        env.reset(corner=corner or config.target_corners[0])
        out = []
        for vp in viewpoints:
            env.set_viewpoint(vp)
            out.append(env.render(size).transpose(1, 2, 0))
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
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
