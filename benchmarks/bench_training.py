"""World-model training at the machine's speed: throughput, GFLOP/s, the conv peak, and
held-out loss per image seen, side by side in one run. One torch thread, as in a run.

Prints, in this order:

1. **The convolution peak**: each VAE encoder convolution's forward pass at batch 256,
   timed alone (contiguous and ``channels_last``); the best GFLOP/s is the peak that the
   training's figure is held against.
2. **VAE training throughput** (images/s and GFLOP/s) of ``standard``'s settings (batch
   16, ``vae_kernels = "reference"``) beside the fast kernels at batches 16 to 256, on the
   same random images. GFLOP/s counts the model's useful work: 2 FLOP a multiply-add,
   training = 3 x the forward pass (forward, input and weight gradients); the fast
   kernels' padding taps are not counted.
3. **MDN-RNN training throughput** (32-step sequences/s) at batches 16 to 128.
4. **Held-out loss per image seen**: the VAE trained on one view's real rollouts at
   ``standard``'s settings and at ``decision``'s (both to ``decision``'s 8 epochs, the
   same images an epoch): the held-out loss after each epoch (the same KL-tolerant loss,
   fp32) and the CPU seconds so far.
5. With ``--precision``: bf16 against fp32 training and encoding (the earlier benchmark).

    python -P benchmarks/bench_training.py                       # ~8 min idle
    python -P benchmarks/bench_training.py --no-loss             # the throughput, ~2 min
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from vpopt.experiment.runner import cpu_model
from vpopt.objective.budget import get_budget
from vpopt.objective.data import collect, split_rollouts
from vpopt.scene import SceneConfig, Viewpoint
from vpopt.worldmodel.compute import FrameEncoder, cpu_has_bf16
from vpopt.worldmodel.fitting import generator
from vpopt.worldmodel.mdrnn import MDRNN, mdrnn_loss
from vpopt.worldmodel.train_vae import _vae_epoch, flat_frames, train_vae
from vpopt.worldmodel.vae import VAE, encode_mean, vae_loss


def forward_macs(model: VAE) -> int:
    """Multiply-adds of one image's forward pass, from the layers' shapes."""
    macs, side = 0, model.image_size
    for layer in model.encoder:
        if isinstance(layer, nn.Conv2d):
            side = (side - layer.kernel_size[0]) // layer.stride[0] + 1
            macs += side * side * layer.out_channels * layer.in_channels * layer.kernel_size[0] ** 2
    macs += 2 * model.fc_mu.in_features * model.latent_dim + model.decoder_fc.weight.numel()
    side = 1
    for layer in model.decoder:
        if isinstance(layer, nn.ConvTranspose2d):
            macs += side * side * layer.in_channels * layer.out_channels * layer.kernel_size[0] ** 2
            side = (side - 1) * layer.stride[0] + layer.kernel_size[0]
    return macs


def timed(fn, min_seconds: float = 2.0) -> float:
    """Seconds a call, over enough calls to take ``min_seconds`` (after one warm-up)."""
    fn()
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < min_seconds or n < 3:
        fn()
        n += 1
    return (time.perf_counter() - start) / n


def conv_peak(batch: int = 256) -> list[tuple[str, str, float]]:
    """``(layer, layout, GFLOP/s)`` of the encoder's convolutions, forward, at ``batch``."""
    rows, side, model = [], 64, VAE()
    for i, layer in enumerate(m for m in model.encoder if isinstance(m, nn.Conv2d)):
        out = (side - layer.kernel_size[0]) // layer.stride[0] + 1
        k2 = layer.kernel_size[0] ** 2
        flops = 2 * batch * out * out * layer.out_channels * layer.in_channels * k2
        for fmt, name in ((torch.contiguous_format, "contiguous"),
                          (torch.channels_last, "channels_last")):
            x = torch.rand(batch, layer.in_channels, side, side).contiguous(memory_format=fmt)
            w = layer.weight.detach().contiguous(memory_format=fmt)
            with torch.no_grad():
                seconds = timed(lambda x=x, w=w, b=layer.bias: F.conv2d(x, w, b, stride=2))
            rows.append((f"conv{i + 1} {layer.in_channels}->{layer.out_channels} @{side}", name,
                         flops / seconds / 1e9))
        side = out
    return rows


def vae_step_rate(kernels: str, batch: int) -> float:
    """Images/s of VAE training steps (Adam, the KL-tolerant loss) on random images."""
    torch.manual_seed(0)
    fmt = torch.channels_last if kernels == "fast" else torch.contiguous_format
    model = VAE()
    model.encoder.to(memory_format=fmt)  # as train_vae lays the model out
    opt = torch.optim.Adam(model.parameters(), 1e-3, fused=kernels == "fast")  # as train_vae
    x = torch.rand(batch, 3, 64, 64).contiguous(memory_format=fmt)

    def step() -> None:
        recon, mu, log_sigma = model(x, kernels=kernels)
        loss = vae_loss(recon, x, mu, log_sigma, 0.5)["loss"]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    return batch / timed(step, 4.0)


def mdrnn_step_rate(batch: int, seq_len: int = 32) -> float:
    """32-step sequences/s of MDN-RNN training steps on random latents."""
    torch.manual_seed(0)
    model = MDRNN(32, 3, 256, 5)
    opt = torch.optim.Adam(model.parameters(), 1e-3)
    z, a = torch.randn(seq_len, batch, 32), torch.randn(seq_len, batch, 3)
    r, done, mask = torch.randn(seq_len, batch), torch.zeros(seq_len, batch), torch.ones(
        seq_len, batch)

    def step() -> None:
        out, _, _ = model(z, a)
        loss = mdrnn_loss(out, z, r, done, mask)["loss"]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    return batch / timed(step, 3.0)


def throughput_tables(batches: list[int]) -> None:
    peak_rows = conv_peak()
    peak = max(g for _, _, g in peak_rows)
    print("| encoder convolution, batch 256 | layout | GFLOP/s |\n|---|---|---|")
    for name, layout, gflops in peak_rows:
        print(f"| {name} | {layout} | {gflops:.1f} |")
    print(f"\nconvolution peak: {peak:.1f} GFLOP/s\n")
    train_gflop = 3 * 2 * forward_macs(VAE()) / 1e9
    print(f"VAE training: {train_gflop:.3f} GFLOP an image (3 x forward)\n")
    print("| kernels | batch | images/s | GFLOP/s | % of conv peak | x standard |")
    print("|---|---|---|---|---|---|")
    base = vae_step_rate("reference", 16)
    rows = [("reference", 16, base)] + [("fast", b, vae_step_rate("fast", b)) for b in batches]
    for kernels, batch, rate in rows:
        gflops = rate * train_gflop
        print(f"| {kernels} | {batch} | {rate:.0f} | {gflops:.1f} | {100 * gflops / peak:.0f}% "
              f"| {rate / base:.2f} |")
    print("\n| MDN-RNN batch | sequences/s |\n|---|---|")
    for batch in (16, 32, 64, 128):
        print(f"| {batch} | {mdrnn_step_rate(batch):.0f} |")


def heldout_fp32(model, held, seed, tol) -> float:
    model.eval()
    with torch.no_grad():
        return _vae_epoch(model, held, 256, generator(seed, 2), None, tol, "fp32")["loss"]


def loss_per_image(data: dict, tr: np.ndarray, ho: np.ndarray, args: argparse.Namespace
                   ) -> None:
    """``standard``'s VAE and ``decision``'s, both run to ``decision``'s epochs on the same
    frames: the held-out loss after each epoch (the same images an epoch) and the CPU
    seconds so far."""
    epochs = get_budget("decision").vae_epochs
    settings = {"standard (reference kernels, batch 16)": get_budget(
        "standard", vae_epochs=epochs, lr_patience=9, stop_patience=9),
        "decision (fast kernels, batch 16)": get_budget(
            "decision", lr_patience=9, stop_patience=9),
        "decision's first definition (fast kernels, batch 16, then 128 at lr 0.003 from "
        "epoch 3)": get_budget("standard", vae_epochs=epochs, lr_patience=9, stop_patience=9,
                               vae_kernels="fast", vae_ramp_epoch=3)}
    if args.large_batch:  # docs/signal.md's first table (lr halved after 3 bad epochs)
        first = {"vae_epochs": epochs, "lr_patience": 3, "stop_patience": 9}
        settings["standard's settings, lr halved after 3 bad epochs"] = get_budget(
            "standard", **first)
        for batch, lr in ((64, 2e-3), (128, 3e-3)):
            settings[f"fast kernels, batch {batch} throughout, lr {lr:g}"] = get_budget(
                "standard", **first, vae_batch=batch, vae_lr=lr, vae_kernels="fast")
        settings["fast kernels, batch 16 for 2 epochs, then 128 at lr 0.003"] = get_budget(
            "standard", **first, vae_kernels="fast", vae_ramp_epoch=3)
    frames = data["frames"]
    n = flat_frames(frames[tr]).shape[0]
    print(f"\nHeld-out loss per image seen: {n} training frames an epoch, "
          f"{flat_frames(frames[ho]).shape[0]} held out, seed {args.seed} (no early stop; "
          f"standard stops at its epoch {get_budget('standard').vae_epochs}); each cell: "
          "held-out loss / CPU seconds so far")
    print("| settings | " + " | ".join(f"epoch {e}" for e in range(1, epochs + 1))
          + " |\n|---|" + "---|" * epochs)
    for label, budget in settings.items():
        start = time.process_time()
        seconds: list[float] = []

        def tick(epoch, total, metrics, seconds=seconds, start=start):
            seconds.append(time.process_time() - start)
        _, hist = train_vae(frames[tr], frames[ho], budget, args.seed, tick,
                            check_collapse=False, kernels=budget.vae_kernels)
        cells = [f"{e['heldout_loss']:.1f} / {t:.0f}" for e, t in zip(hist["epochs"], seconds,
                                                                        strict=True)]
        print(f"| {label} | " + " | ".join(cells) + " |")


def bench_encoder(vae, frames: np.ndarray, repeats: int = 5) -> list[tuple[str, float, float]]:
    ref = encode_mean(vae, frames)
    rows = []
    for precision in ("fp32", "bf16"):
        enc = FrameEncoder(vae, "cpu", precision)
        enc(frames[:32])
        t0 = time.perf_counter()
        for _ in range(repeats):
            for i in range(0, len(frames), 32):
                enc(frames[i:i + 32])
        ms = (time.perf_counter() - t0) / repeats / len(frames) * 1000
        err = float(np.abs(enc.encode_all(frames) - ref).max() / ref.std())
        rows.append((precision, ms, err))
    return rows


def precision_tables(data: dict, tr: np.ndarray, ho: np.ndarray, seed: int) -> None:
    budget = get_budget("quick", vae_epochs=2)
    held = flat_frames(data["frames"][ho])
    print("\n| training precision | s/epoch | held-out loss (fp32 eval) |\n|---|---|---|")
    models = {}
    for precision in ("fp32", "bf16"):
        model, hist = train_vae(data["frames"][tr], data["frames"][ho], budget, seed,
                                check_collapse=False, precision=precision)
        per_epoch = np.mean([e["seconds"] for e in hist["epochs"]])
        loss = heldout_fp32(model, held, seed, budget.vae_kl_tolerance)
        print(f"| {precision} | {per_epoch:.1f} | {loss:.1f} |")
        models[precision] = model
    print("\n| encoder precision | ms/image (batch 32) | max latent error / latent sd |")
    print("|---|---|---|")
    for precision, ms, err in bench_encoder(models["fp32"], held[:512]):
        print(f"| {precision} | {ms:.3f} | {err:.4f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rollouts", type=int, default=100)
    ap.add_argument("--batches", default="16,64,128,256", help="fast kernels' batches timed")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--precision", action="store_true", help="also bf16 against fp32")
    ap.add_argument("--no-loss", action="store_true", help="throughput tables only")
    ap.add_argument("--large-batch", action="store_true",
                    help="also docs/signal.md's first plateau table (batch 64 and 128 from "
                         "the first epoch, and the ramp; lr halved after 3 bad epochs)")
    ap.add_argument("--loss-only", action="store_true",
                    help="the held-out loss table only (its seconds are CPU seconds, so it "
                         "may share the machine; the throughput tables need idle cores)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(f"{cpu_model()}; torch {torch.__version__}, capability "
          f"{torch.backends.cpu.get_cpu_capability()}, one thread; CPU bf16: {cpu_has_bf16()}\n")
    if not args.loss_only:
        throughput_tables([int(b) for b in args.batches.split(",")])
    if args.no_loss and not args.precision:
        return
    data = collect(Viewpoint(90, 30), SceneConfig(), args.rollouts,
                   np.random.default_rng(args.seed))
    tr, ho = split_rollouts(data["corners"], 0.15, np.random.default_rng(1))
    if not args.no_loss:
        loss_per_image(data, tr, ho, args)
    if args.precision:
        precision_tables(data, tr, ho, args.seed)


if __name__ == "__main__":
    main()
