"""Where and in what precision the networks run: ``device`` and ``precision`` settings.

``resolve_device("auto" | "cpu" | "cuda")``: ``auto`` is CUDA when torch sees a GPU, else
the CPU; ``cuda`` without one is a clear ``ValueError`` (never a silent CPU run).

``resolve_precision("auto" | "fp32" | "bf16", device)``: ``auto`` is bf16 on a CUDA device
and on a CPU with native bf16 matrix units (Intel AMX or AVX-512 BF16, read from
``/proc/cpuinfo``), fp32 elsewhere. Measured here (Xeon with AMX, one thread, batch 32,
``benchmarks/bench_training.py``): the encoder of a trained VAE in bf16 with
``channels_last`` takes 0.19 ms per image against 0.53 in fp32, and its latent means differ
from fp32 by at most 2.3% of their spread (``tests/objective/test_dream_and_compute.py``
bounds it at 2%, on an untrained VAE). The resolved pair is part of a run's cache key, so a
bf16 result is never reused as an fp32 one. VAE training stays fp32 by default
(``Budget.train_precision``).

``FrameEncoder`` is the one place frames become latents at inference time (the lockstep
evaluator every frame, the latent stage once per run): uint8 ``(N, 3, 64, 64)`` ->
float32 ``mu (N, 32)`` on the CPU, whatever the device.
"""

from __future__ import annotations

import contextlib
import copy
import functools
from pathlib import Path
from typing import Any

import numpy as np
import torch

from vpopt.worldmodel.vae import VAE, to_float_images

DEVICES = ("auto", "cpu", "cuda")
PRECISIONS = ("auto", "fp32", "bf16")


@functools.lru_cache(maxsize=1)
def cpu_bf16_unit() -> str:
    """This CPU's native bf16 matrix instructions: ``"amx_bf16"`` (Intel AMX),
    ``"avx512_bf16"``, or ``""`` (none, or no ``/proc/cpuinfo``)."""
    try:
        flags = set(Path("/proc/cpuinfo").read_text().split())
    except OSError:
        return ""
    return next((unit for unit in ("amx_bf16", "avx512_bf16") if unit in flags), "")


def cpu_has_bf16() -> bool:
    """Whether this CPU has native bf16 matrix instructions (AMX-BF16 or AVX512-BF16)."""
    return bool(cpu_bf16_unit())


def resolve_device(device: str) -> torch.device:
    if device not in DEVICES:
        raise ValueError(f"unknown device {device!r}; allowed: {', '.join(DEVICES)}")
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError("device 'cuda' was asked for but torch sees no CUDA GPU "
                         f"(torch {torch.__version__}); use device 'auto' or 'cpu'")
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    return torch.device(device)


def resolve_precision(precision: str, device: torch.device) -> str:
    if precision not in PRECISIONS:
        raise ValueError(f"unknown precision {precision!r}; allowed: {', '.join(PRECISIONS)}")
    if precision != "auto":
        return precision
    return "bf16" if device.type == "cuda" or cpu_has_bf16() else "fp32"


def resolved(device: str, precision: str) -> dict[str, str]:
    """The concrete ``{"device", "precision"}`` a setting means on this machine."""
    dev = resolve_device(device)
    return {"device": dev.type, "precision": resolve_precision(precision, dev)}


def autocast(device: torch.device, precision: str) -> contextlib.AbstractContextManager[Any]:
    """bf16 autocast for ``precision == "bf16"``, else a no-op context."""
    if precision == "bf16":
        return torch.autocast(device.type, dtype=torch.bfloat16)
    return contextlib.nullcontext()


class FrameEncoder:
    """Latent means of frames with a frozen copy of a VAE's encoder (see the module doc).

    The copy lives on ``device`` in ``channels_last`` layout (faster convolutions on the CPU
    in both precisions); the caller's VAE is never modified.
    """

    def __init__(self, vae: VAE, device: str = "auto", precision: str = "auto") -> None:
        self.device = resolve_device(device)
        self.precision = resolve_precision(precision, self.device)
        model = copy.deepcopy(vae).eval().to(self.device)
        self.model = model.to(memory_format=torch.channels_last)
        self.channels, self.size = vae.config["channels"], vae.image_size
        self.latent_dim = vae.latent_dim

    @torch.no_grad()
    def __call__(self, images: Any) -> torch.Tensor:
        """``images (N, C, 64, 64)`` uint8 or float in [0, 1] -> ``mu (N, L)`` float32, CPU."""
        x = to_float_images(images, self.channels, self.size).to(self.device)
        x = x.contiguous(memory_format=torch.channels_last)
        with autocast(self.device, self.precision):
            h = self.model.encoder(x)
            mu = self.model.fc_mu(h)
        return mu.float().cpu()

    def encode_all(self, frames: np.ndarray, batch_size: int = 256) -> np.ndarray:
        """``frames (..., C, 64, 64)`` -> float32 ``(..., L)``, in batches."""
        lead = frames.shape[:-3]
        flat = frames.reshape((-1, *frames.shape[-3:]))
        out = [self(flat[i:i + batch_size]) for i in range(0, flat.shape[0], batch_size)]
        mu = torch.cat(out) if out else torch.zeros(0, self.latent_dim)
        return mu.numpy().astype(np.float32).reshape((*lead, self.latent_dim))
