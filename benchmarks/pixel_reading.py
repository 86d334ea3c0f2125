"""What a world model's frames show: the pixel corner probe of world-noise cells.

``decision``'s miss rule (``probe_reference = "pixels"``, ``vpopt.objective.vae_attempts``)
judges a VAE's latent corner accuracy against ``stages.pixel_probe`` on the same frames.
This recollects a cell's rollouts (the ``data`` stage of seed ``SEEDS[node]`` at the view,
into a temporary folder) and prints that reading; ``--design`` reads the nested design's
8 views (``noise_split.DESIGN_VIEWS``) at seeds s0-s2, two processes, and prints the
table with the threshold below which ``decision`` calls an attempt a miss. Measured on
the AVX2-only AMD EPYC, 2026-12-21: the wall scene's core (``occluded-wall``, 270, 15,
s0) 0.26; ``steep`` s2 (paper scene, 0, 80) 1.0
(``world-noise/amd-epyc/decision/steep_s2.json``'s ``pixel_check``). The design's table
(its ``hidden`` view is ``scenes/occluded.toml``'s, 0.68-0.72):
``fidelity-results/pixel-readings.md``.

    python -P benchmarks/pixel_reading.py occluded-wall 270 15 0
    python -P benchmarks/pixel_reading.py paper 0 80 2
    python -P benchmarks/pixel_reading.py --design > benchmarks/fidelity-results/pixel-readings.md
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from vpopt.experiment.files import seed_list
from vpopt.experiment.runner import cpu_model
from vpopt.objective import noise_split, pipeline, stages
from vpopt.objective.budget import get_budget
from vpopt.objective.data import split_rollouts
from vpopt.objective.progress import Bars
from vpopt.scene.config import SceneConfig
from vpopt.scene.files import load_scene
from vpopt.scene.viewpoint import Viewpoint
from vpopt.worldmodel.compute import cpu_bf16_unit


def reading(scene_name: str, theta: float, phi: float, node: int) -> dict:
    """The pixel probe of seed ``node``'s rollouts at one view (``decision``'s data)."""
    import torch

    torch.set_num_threads(1)
    scene = SceneConfig() if scene_name == "paper" else load_scene(scene_name)
    seed, budget = seed_list(0, max(3, node + 1))[node], get_budget("decision")
    ss = pipeline.streams(seed)
    with tempfile.TemporaryDirectory() as d:
        data, _ = stages.data_stage(Path(d), Viewpoint(theta, phi), scene, budget,
                                    ss["data"], Bars(enabled=False))
        train, held = split_rollouts(data["corners"], budget.heldout_fraction,
                                     np.random.default_rng(ss["split"]))
        return {"seed": seed, **stages.pixel_probe(data, train, held)}


def design_table() -> str:
    from joblib import Parallel, delayed

    views = noise_split.DESIGN_VIEWS
    cells = [(v, n) for n in range(3) for v in views]
    t0 = time.perf_counter()
    out = Parallel(n_jobs=2)(delayed(reading)(v[1], v[2], v[3], n) for v, n in cells)
    acc = {(v[0], n): r["corner_accuracy"] for (v, n), r in zip(cells, out, strict=True)}
    threshold = get_budget("decision").probe_min_accuracy
    lines = [f"# Pixel readings of the nested design's frames ({cpu_model()}, bf16 unit "
             f"{cpu_bf16_unit() or 'none'}, "
             f"{time.strftime('%Y-%m-%d')}, {time.perf_counter() - t0:.0f} s wall, 2 "
             "processes)", "",
             "`python -P benchmarks/pixel_reading.py --design`: `stages.pixel_probe`'s target "
             "corner accuracy on each world model's rollouts (`decision`'s data, seeds s0-s2 "
             "of `seed_list(0, 3)`; chance 0.25). `decision` calls a VAE attempt below "
             f"{threshold} a miss only if it is also below {threshold} x this.", "",
             "| view | θ, φ | s0 | s1 | s2 | miss below |", "|---|---|---|---|---|---|"]
    for label, scene, theta, phi in views:
        row = [acc[(label, n)] for n in range(3)]
        lines.append(f"| {label} ({scene}) | {theta:g}°, {phi:g}° | "
                     + " | ".join(f"{a:.2f}" for a in row)
                     + f" | {threshold * min(row):.2f}–{threshold * max(row):.2f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", help="'paper', a scene's name or file")
    ap.add_argument("theta", type=float, nargs="?")
    ap.add_argument("phi", type=float, nargs="?")
    ap.add_argument("node", type=int, nargs="?", help="world-model seed index (s0 = 0)")
    ap.add_argument("--design", action="store_true",
                    help="the nested design's 8 views x 3 seeds, as a markdown table")
    args = ap.parse_args(argv)
    if args.design:
        print(design_table(), end="")
        return 0
    if args.node is None:
        ap.error("give scene, theta, phi and node, or --design")
    print(json.dumps(reading(args.scene, args.theta, args.phi, args.node)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
