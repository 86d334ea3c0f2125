"""Scene throughput on one core: render alone, IK + joint reset alone, full env step.

    python benchmarks/bench_scene.py [--frames 400]

Prints a markdown table of frames per second for both visual detail levels at 64x64 and
256x256. Rendering is PyBullet's software TinyRenderer; everything runs in this process.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from vpopt.scene import SceneConfig, Viewpoint
from vpopt.scene.env import ReachEnv


def _rate(fn, frames: int) -> float:
    fn()  # warm-up
    start = time.perf_counter()
    for _ in range(frames):
        fn()
    return frames / (time.perf_counter() - start)


def measure(detail: str, size: int, frames: int) -> dict[str, float]:
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.05, 0.05, (frames + 1, 3))
    with ReachEnv(Viewpoint(45, 30), SceneConfig(visual_detail=detail, image_size=size)) as env:
        env.reset(corner="far_left")
        render = _rate(env.render, frames)
        i = iter(actions)

        def ik_step():
            if env.frame >= env.config.episode_frames:
                env.reset(corner="far_left")
            env.apply(next(i))

        ik = _rate(ik_step, frames)
        j = iter(actions)

        def full_step():
            if env.frame >= env.config.episode_frames:
                env.reset(corner="far_left")
            env.step(next(j))

        full = _rate(full_step, frames)
    return {"render": render, "ik": ik, "step": full}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=400)
    args = parser.parse_args()
    cpu = f"{platform.machine()}, {os.cpu_count()} cores visible, one used"
    print(f"# bench_scene: {args.frames} frames per cell, {cpu}\n")
    print("| visual detail | size | render fps | IK + step fps | env step with render fps |")
    print("|---|---|---|---|---|")
    for detail in ("stock", "simplified"):
        for size in (64, 256):
            r = measure(detail, size, args.frames)
            print(f"| {detail} | {size} | {r['render']:.0f} | {r['ik']:.0f} | {r['step']:.0f} |")


if __name__ == "__main__":
    main()
