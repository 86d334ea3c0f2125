"""What a world model's frames show: the pixel corner probe of one world-noise cell.

``decision``'s miss rule (``probe_reference = "pixels"``, ``vpopt.objective.vae_attempts``)
judges a VAE's latent corner accuracy against ``stages.pixel_probe`` on the same frames.
This recollects a cell's rollouts (the ``data`` stage of seed ``SEEDS[node]`` at the view,
into a temporary folder) and prints that reading. Measured on the AVX2-only AMD EPYC,
2026-12-21: ``hidden`` s0 (occluded scene, 270, 15) 0.26; ``steep`` s2 (paper scene, 0,
80) 1.0 (``world-noise/amd-epyc/decision/steep_s2.json``'s ``pixel_check``).

    python -P benchmarks/pixel_reading.py scenes/occluded-wall.toml 270 15 0
    python -P benchmarks/pixel_reading.py paper 0 80 2
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

from vpopt.experiment.files import seed_list
from vpopt.objective import pipeline, stages
from vpopt.objective.budget import get_budget
from vpopt.objective.data import split_rollouts
from vpopt.objective.progress import Bars
from vpopt.scene.config import SceneConfig
from vpopt.scene.files import load_scene
from vpopt.scene.viewpoint import Viewpoint


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", help="'paper' or a scene file")
    ap.add_argument("theta", type=float)
    ap.add_argument("phi", type=float)
    ap.add_argument("node", type=int, help="world-model seed index (s0 = 0)")
    args = ap.parse_args(argv)
    scene = SceneConfig() if args.scene == "paper" else load_scene(args.scene)
    seed, budget = seed_list(0, max(3, args.node + 1))[args.node], get_budget("decision")
    ss = pipeline.streams(seed)
    with tempfile.TemporaryDirectory() as d:
        data, _ = stages.data_stage(Path(d), Viewpoint(args.theta, args.phi), scene, budget,
                                    ss["data"], Bars(enabled=False))
        train, held = split_rollouts(data["corners"], budget.heldout_fraction,
                                     np.random.default_rng(ss["split"]))
        print(json.dumps({"seed": seed, **stages.pixel_probe(data, train, held)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
