"""Run directories keyed by what decides a result, and files that can't be half-written.

A run's key is the SHA-256 of (viewpoint, seed, budget, scene, code version); the code
version hashes the source of the layers that compute f (scene, world model, objective), so
an edit to any of them never silently reuses old results. Every stage file is written to a
temporary name and ``os.replace``d into place, its SHA-256 digest in its first line
(``VPOPT-STAGE <hex>``), like the model checkpoints: one file, one write, so no kill can
leave a file and a digest that disagree. A reader that finds the file missing, truncated or
not matching its digest gets ``None`` and redoes the stage.
"""

from __future__ import annotations

import hashlib
import io
import json
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from vpopt.atomic import write_bytes_atomic

_HASHED_LAYERS = ("scene", "worldmodel", "objective")


@lru_cache(maxsize=1)
def code_version() -> str:
    """Digest of the source files that compute f(theta, phi) (first 12 hex digits)."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for layer in _HASHED_LAYERS:
        for path in sorted((root / layer).glob("*.py")):
            if path.name == "cli.py":  # presentation only, cannot change a result
                continue
            h.update(path.name.encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:12]


def run_key(payload: dict[str, Any]) -> str:
    """Stable digest of a JSON-able description of a run."""
    blob = json.dumps(payload, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


_HEADER = b"VPOPT-STAGE "


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``_HEADER + sha256(data) + newline + data`` so a crash leaves the old file or
    the new one, never a mismatch between a file and its digest."""
    write_bytes_atomic(path, _HEADER + _digest(data).encode() + b"\n" + data)


def read_verified(path: Path) -> bytes | None:
    """The payload if ``path`` exists, carries the header and matches its digest; else ``None``
    (files of the earlier sidecar format read as missing and are recomputed)."""
    try:
        blob = path.read_bytes()
    except FileNotFoundError:
        return None
    head, sep, data = blob.partition(b"\n")
    if not sep or not head.startswith(_HEADER):
        return None
    return data if head[len(_HEADER):].decode(errors="replace") == _digest(data) else None


def remove(path: Path) -> None:
    path.unlink(missing_ok=True)
    path.with_name(path.name + ".sha256").unlink(missing_ok=True)  # the earlier sidecar format


def save_npz(path: Path, **arrays: np.ndarray) -> None:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    write_atomic(path, buf.getvalue())


def load_npz(path: Path) -> dict[str, np.ndarray] | None:
    data = read_verified(path)
    if data is None:
        return None
    with np.load(io.BytesIO(data)) as f:
        return {k: f[k] for k in f.files}


def save_json(path: Path, obj: Any) -> None:
    write_atomic(path, json.dumps(obj, indent=2, sort_keys=True).encode())


def load_json(path: Path) -> Any | None:
    data = read_verified(path)
    return None if data is None else json.loads(data)
