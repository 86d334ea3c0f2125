"""Whether two builds of one torch release compute the same bits on this CPU.

``pip install torch==2.13.0`` takes the CPU build (``2.13.0+cpu``) where the machine's
package index offers it, and PyPI's CUDA build (``2.13.0+cu130``) where it does not. A run's
key names the torch version, so the question is whether the two builds give the same
numbers on a CPU: if they do, the key can name what changes numbers (the public version,
the resolved compute, the CPU) and not the build label (``vpopt.objective.pipeline.
keyed_versions``). This script runs the same runs under the python it is started with and
writes what they computed; ``--compare`` tells where two such files differ.

    .venv/bin/python -P benchmarks/wheel_bits.py --out /tmp/cpu.json
    /path/to/cuda-venv/bin/python -P benchmarks/wheel_bits.py --out /tmp/cu130.json
    python -P benchmarks/wheel_bits.py --compare /tmp/cpu.json /tmp/cu130.json

Each run computes from scratch in a fresh folder: the stage digests (the rollouts, the
VAE's and the MDN-RNN's weights: ``vpopt.objective.digests``), the score and every logged
evaluation reward. ``--budgets`` picks the runs: ``smoke`` (seconds) and ``standard``
(about 5 CPU minutes: the full 60 generations).
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

RUNS = {"smoke": ((90.0, 45.0), 0), "standard": ((90.0, 45.0), 0)}


def compute(budgets: list[str]) -> dict:
    import torch

    from vpopt.experiment.runner import cpu_model
    from vpopt.objective import evaluate
    from vpopt.objective.budget import get_budget
    from vpopt.objective.digests import arrays_digest, stage_digests
    from vpopt.scene.config import SceneConfig
    from vpopt.scene.viewpoint import Viewpoint

    out = {"torch": torch.__version__, "cpu": cpu_model(), "python": platform.python_version(),
           "capability": torch.backends.cpu.get_cpu_capability(), "runs": {}}
    for name in budgets:
        (theta, phi), seed = RUNS[name]
        with tempfile.TemporaryDirectory() as tmp:
            start = time.process_time()
            r = evaluate(Viewpoint(theta, phi), seed, get_budget(name), tmp, SceneConfig())
            out["runs"][name] = {
                "viewpoint": [theta, phi], "seed": seed, "score": r.score,
                "curve": arrays_digest({"curve": [c for _, c in r.curve]}),
                "stages": stage_digests(Path(r.run_dir)), "compute": r.compute,
                "cache_key": r.cache_key, "cpu_seconds": time.process_time() - start}
    return out


def compare(a: dict, b: dict) -> str:
    lines = [f"`{a['torch']}` against `{b['torch']}` on {a['cpu']} (torch capability "
             f"{a['capability']} and {b['capability']})", "",
             "| run | rollouts | VAE | MDN-RNN | evaluation rewards | score | run key |",
             "|---|---|---|---|---|---|---|"]
    for name in a["runs"]:
        x, y = a["runs"][name], b["runs"].get(name)
        if y is None:
            lines.append(f"| {name} | not run under `{b['torch']}` |||||")
            continue
        same = [x["stages"][k] == y["stages"][k] for k in ("data", "vae", "mdrnn")]
        same += [x["curve"] == y["curve"], x["score"] == y["score"]]
        cells = ["same bits" if s else "**differ**" for s in same]
        cells[-1] += f" ({x['score']:.6f}" + ("" if same[-1] else f" vs {y['score']:.6f}") + ")"
        key = "same" if x["cache_key"] == y["cache_key"] else "apart"
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {key} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budgets", default="smoke,standard",
                    help=f"comma-separated runs to compute; allowed: {', '.join(RUNS)}")
    ap.add_argument("--out", type=Path, help="write what was computed here (JSON)")
    ap.add_argument("--compare", nargs=2, type=Path, metavar=("A", "B"),
                    help="two files written by --out: print where they differ")
    args = ap.parse_args(argv)
    if args.compare:
        a, b = (json.loads(p.read_text()) for p in args.compare)
        print(compare(a, b))
        return 0
    budgets = [b for b in args.budgets.split(",") if b]
    bad = [b for b in budgets if b not in RUNS]
    if bad or not args.out:
        raise SystemExit(f"unknown runs {bad}; allowed: {', '.join(RUNS)}" if bad
                         else "--out is required (or --compare A B)")
    result = compute(budgets)
    args.out.write_text(json.dumps(result, indent=1))
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
