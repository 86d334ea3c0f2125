"""Throughput of the controller's population evaluation: lockstep vs one at a time.

    python benchmarks/bench_objective.py [--popsize 8] [--quick-eval]

For the stock and the simplified scene, in one run: render-only frames/s (the floor), the
lockstep evaluator's frames/s (all P x 4 episodes advance together, one batched VAE and LSTM
call per frame), the naive loop's frames/s (one candidate, one episode, batch 1), and the
lockstep evaluator in two processes at once (population halves, one per core). Untrained
networks cost exactly what trained ones do, so none are trained here. ``--quick-eval`` also
times one full ``quick`` evaluation (minutes). Targets (issue 3): stock lockstep >= 75% of
render-only and >= 1.3x naive; simplified >= 2x naive and >= 1,000 frames/s on two cores.
A last table sets fp32 beside bf16 (``channels_last`` encoder, autocast dream cell).
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time

import numpy as np


def _evaluator(detail: str, popsize: int, precision: str = "fp32"):
    import torch

    from vpopt.objective.lockstep import PopulationEvaluator
    from vpopt.scene import SceneConfig, Viewpoint
    from vpopt.worldmodel.mdrnn import MDRNN
    from vpopt.worldmodel.vae import VAE

    torch.set_num_threads(1)
    torch.manual_seed(0)
    scene = SceneConfig(visual_detail=detail)
    return PopulationEvaluator(Viewpoint(45, 30), scene, VAE().eval(), MDRNN().eval().cell(),
                               scene.target_corners, popsize, precision=precision)


def _params(popsize: int) -> np.ndarray:
    return np.random.default_rng(0).normal(0.0, 0.1, (popsize, 867))


def render_fps(ev, frames: int = 400) -> float:
    env = ev.envs[0]
    env.reset(corner="far_left")
    start = time.perf_counter()
    for _ in range(frames):
        env.render()
    return frames / (time.perf_counter() - start)


def lockstep_fps(detail: str, popsize: int, naive: bool = False,
                 precision: str = "fp32") -> float:
    with _evaluator(detail, popsize, precision) as ev:
        run = ev.evaluate_naive if naive else ev.evaluate
        run(_params(popsize)[:1])  # warm-up
        before, start = ev.frames_run, time.perf_counter()
        run(_params(popsize))
        return (ev.frames_run - before) / (time.perf_counter() - start)


def two_process_fps(detail: str, popsize: int) -> float:
    from joblib import Parallel, delayed, parallel_config

    half = max(1, popsize // 2)
    with parallel_config(backend="loky", inner_max_num_threads=1):
        Parallel(n_jobs=2)(delayed(lockstep_fps)(detail, 1) for _ in range(2))  # spawn workers
        # each worker times its own half; they run at the same time, so the rates add
        rates = Parallel(n_jobs=2)(delayed(lockstep_fps)(detail, half) for _ in range(2))
    return float(sum(rates))


def dream_steps_per_s(popsize: int, precision: str, generations: int = 3) -> float:
    """Agent-steps/s of ``DreamEvaluator`` (2 dreams per corner, temperature 1)."""
    import torch

    from vpopt.objective.dream import DreamEvaluator
    from vpopt.worldmodel.mdrnn import MDRNN

    torch.set_num_threads(1)
    torch.manual_seed(0)
    dream = DreamEvaluator(MDRNN().eval(), torch.randn(4, 32), 0.05, 50, 1.0, 2, 0, precision)
    dream.evaluate(_params(popsize), 0)  # warm-up
    steps, seconds = dream.steps_run, dream.seconds
    for g in range(1, generations + 1):
        dream.evaluate(_params(popsize), g)
    return (dream.steps_run - steps) / (dream.seconds - seconds)


def precision_table(popsize: int) -> None:
    print("\n| precision | lockstep fps (simplified) | dream agent-steps/s (popsize 24) |")
    print("|---|---|---|")
    for precision in ("fp32", "bf16"):
        fps = lockstep_fps("simplified", popsize, precision=precision)
        print(f"| {precision} | {fps:.0f} | {dream_steps_per_s(24, precision):.0f} |")


def quick_eval_seconds() -> float:
    from vpopt.objective import evaluate
    from vpopt.objective.budget import get_budget
    from vpopt.scene import Viewpoint

    with tempfile.TemporaryDirectory() as runs:
        start = time.perf_counter()
        evaluate(Viewpoint(90, 30), 0, get_budget("quick"), runs)
        return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--popsize", type=int, default=8)
    parser.add_argument("--quick-eval", action="store_true", help="also time a quick run")
    args = parser.parse_args()
    print(f"# bench_objective: popsize {args.popsize} x 4 corners, {platform.machine()}, "
          f"{os.cpu_count()} cores\n")
    print("| scene | render-only fps | lockstep fps | naive fps | lockstep / render | "
          "lockstep / naive | lockstep, 2 processes fps |")
    print("|---|---|---|---|---|---|---|")
    for detail in ("stock", "simplified"):
        with _evaluator(detail, 1) as ev:
            render = render_fps(ev)
        lock = lockstep_fps(detail, args.popsize)
        naive = lockstep_fps(detail, args.popsize, naive=True)
        both = two_process_fps(detail, args.popsize)
        print(f"| {detail} | {render:.0f} | {lock:.0f} | {naive:.0f} | {lock / render:.2f} | "
              f"{lock / naive:.2f} | {both:.0f} |")
    precision_table(args.popsize)
    if args.quick_eval:
        print(f"\nquick evaluation (simplified scene, theta=90 phi=30, seed 0): "
              f"{quick_eval_seconds():.0f} s wall")


if __name__ == "__main__":
    main()
