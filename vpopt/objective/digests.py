"""Digests of what a run computed, for comparing two machines, wheels or sessions.

Digests hash array *contents* (not file bytes: ``np.savez`` and ``torch.save`` write zip
timestamps), so the same numbers give the same digest on any day; the golden test
(``tests/objective/test_golden.py``) and ``benchmarks/wheel_bits.py`` compare them.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np


def arrays_digest(arrays: dict[str, Any]) -> str:
    """A 16-hex digest of named arrays (names, dtypes, shapes and bytes)."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(np.asarray(arrays[name]))
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def stage_digests(run_dir: Path) -> dict[str, str]:
    """``{"data", "vae", "mdrnn"}`` digests of the stage files in ``run_dir``."""
    import torch

    from vpopt.objective.cache import load_npz
    from vpopt.worldmodel.checkpoint import load_checkpoint
    from vpopt.worldmodel.mdrnn import MDRNN
    from vpopt.worldmodel.vae import VAE

    data = load_npz(run_dir / "data.npz")
    data.pop("seconds", None)
    out = {"data": arrays_digest(data)}
    for name, cls in (("vae", VAE), ("mdrnn", MDRNN)):
        model, _ = load_checkpoint(run_dir / f"{name}.ckpt", cls)
        with torch.no_grad():
            out[name] = arrays_digest({k: v.detach().float().numpy()
                                        for k, v in model.state_dict().items()})
    return out
