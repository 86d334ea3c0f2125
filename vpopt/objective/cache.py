"""Run directories keyed by what decides a result, and files that can't be half-written.

A run's key is the SHA-256 of (viewpoint, seed, budget, scene, the objective's declared
version, the resolved compute, the package versions): :func:`run_key`. The version is
declared, not derived from the source (``vpopt.objective.base.Objective.version``), so
adding a file or a refactor keeps every committed run; a change of numbers without a
version bump fails the golden tests. :func:`finished_run` finds a run finished under
any compute resolution a budget's ``auto`` settings admit (the portable lookup).

Every stage file is written to a
temporary name and ``os.replace``d into place, its SHA-256 digest in its first line
(``VPOPT-STAGE <hex>``), like the model checkpoints: one file, one write, so no kill can
leave a file and a digest that disagree. A reader that finds the file missing, truncated or
not matching its digest gets ``None`` and redoes the stage.
"""

from __future__ import annotations

import hashlib
import io
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from vpopt.atomic import write_bytes_atomic

#: Every (device, precision) a run can resolve to, in the portable lookup's order.
RESOLUTIONS = (("cpu", "bf16"), ("cpu", "fp32"), ("cuda", "bf16"), ("cuda", "fp32"))


def run_key(payload: dict[str, Any]) -> str:
    """Stable digest of a JSON-able description of a run."""
    blob = json.dumps(payload, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def admitted(device: str, precision: str) -> list[dict[str, str]]:
    """The resolutions a budget's ``device`` and ``precision`` settings admit.

    ``auto`` means "whatever this machine does best", so a run finished under any
    resolution answers it: a study started on a CPU with AMX (``cpu/bf16``) and resumed
    on one without (``cpu/fp32``) recomputes nothing. An explicit setting admits itself.
    """
    return [{"device": d, "precision": p} for d, p in RESOLUTIONS
            if device in ("auto", d) and precision in ("auto", p)]


def finished_run(runs_dir: Path, payload_for: Callable[[dict[str, str]], dict[str, Any]],
                 resolutions: list[dict[str, str]]) -> tuple[str, dict[str, Any]] | None:
    """``(key, stored result)`` of the first resolution in ``resolutions`` whose run
    directory holds a verified ``result.json``; ``payload_for(compute)`` is the run's
    payload under that resolution (what a key names can depend on it: the torch build
    label, ``vpopt.objective.result.keyed_versions``).

    The order is fixed (``RESOLUTIONS``, the local one included and not first), so every
    machine holding the same run directories gives the same answer.
    """
    for compute in resolutions:
        key = run_key(payload_for(compute))
        stored = load_json(Path(runs_dir) / key / "result.json")
        if stored is not None:
            return key, stored
    return None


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
