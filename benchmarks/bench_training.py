"""VAE training and frame encoding in fp32 vs bf16, side by side on the same data.

Trains the paper's VAE on one viewpoint's random rollouts twice with the same seed, once
per precision, and prints seconds per epoch and the held-out loss of each (both held-out
losses computed in fp32, so the comparison is of the trained weights, not the arithmetic);
then the frame encoder's milliseconds per image and its latent error against fp32. One
torch thread, as in a run.

    python benchmarks/bench_training.py --rollouts 40 --epochs 2
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from vpopt.objective.budget import get_budget
from vpopt.objective.data import collect, split_rollouts
from vpopt.scene import SceneConfig, Viewpoint
from vpopt.worldmodel.compute import FrameEncoder, cpu_has_bf16
from vpopt.worldmodel.fitting import generator
from vpopt.worldmodel.train_vae import _vae_epoch, flat_frames, train_vae
from vpopt.worldmodel.vae import encode_mean


def heldout_fp32(model, held, seed, tol) -> float:
    model.eval()
    with torch.no_grad():
        return _vae_epoch(model, held, 256, generator(seed, 2), None, tol, "fp32")["loss"]


def bench_encoder(vae, frames: np.ndarray, repeats: int = 5) -> list[tuple[str, float, float]]:
    ref = encode_mean(vae, frames)
    rows = []
    for precision in ("fp32", "bf16"):
        enc = FrameEncoder(vae, "cpu", precision)
        enc(frames[:32])
        t0 = time.perf_counter()
        for _ in range(repeats):
            for i in range(0, len(frames), 32):
                mu = enc(frames[i:i + 32])
        ms = (time.perf_counter() - t0) / repeats / len(frames) * 1000
        err = float(np.abs(enc.encode_all(frames) - ref).max() / ref.std())
        rows.append((precision, ms, err))
        del mu
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rollouts", type=int, default=40)
    ap.add_argument("--epochs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.set_num_threads(1)
    scene = SceneConfig()
    data = collect(Viewpoint(90, 30), scene, args.rollouts, np.random.default_rng(args.seed))
    tr, ho = split_rollouts(data["corners"], 0.15, np.random.default_rng(1))
    budget = get_budget("quick", vae_epochs=args.epochs)
    train, held = data["frames"][tr], flat_frames(data["frames"][ho])
    print(f"VAE: {flat_frames(train).shape[0]} training frames, {held.shape[0]} held out, "
          f"{args.epochs} epochs, batch {budget.vae_batch}; CPU bf16: {cpu_has_bf16()}")
    print("| precision | s/epoch | held-out loss (fp32 eval) |\n|---|---|---|")
    models = {}
    for precision in ("fp32", "bf16"):
        model, hist = train_vae(train, data["frames"][ho], budget, args.seed,
                                check_collapse=False, precision=precision)
        per_epoch = np.mean([e["seconds"] for e in hist["epochs"]])
        loss = heldout_fp32(model, held, args.seed, budget.vae_kl_tolerance)
        print(f"| {precision} | {per_epoch:.1f} | {loss:.1f} |")
        models[precision] = model
    print("\n| encoder precision | ms/image (batch 32) | max latent error / latent sd |")
    print("|---|---|---|")
    for precision, ms, err in bench_encoder(models["fp32"], held[:512]):
        print(f"| {precision} | {ms:.3f} | {err:.4f} |")


if __name__ == "__main__":
    main()
