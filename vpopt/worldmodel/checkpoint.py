"""Checksummed, atomically written model checkpoints.

File layout (one file, no sidecar)::

    b"VPOPT-CKPT\\n" | sha256 hex of payload (64 ASCII) | b"\\n" | payload length | b"\\n" | payload

The payload is ``torch.save`` of ``{"format", "class", "config", "state_dict", "meta"}``
where ``config`` is the model's constructor arguments (``model.config``) and ``meta`` a
JSON string. Loading checks the magic, the length and the hash before unpickling, with
``torch.load(weights_only=True)``, so a truncated, corrupted or foreign file raises
``CorruptCheckpointError`` instead of a confusing pickle error or silently wrong weights.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import torch
from torch import nn

from vpopt.atomic import write_bytes_atomic

_MAGIC = b"VPOPT-CKPT\n"
_FORMAT = 1

M = TypeVar("M", bound=nn.Module)


class CorruptCheckpointError(ValueError):
    """The checkpoint file is truncated, corrupted, or not a vpopt checkpoint."""


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray | torch.Tensor):
        return obj.tolist()
    raise TypeError(f"checkpoint meta value of type {type(obj).__name__} is not JSON-serialisable")


def _encode(model: nn.Module, meta: dict[str, Any] | None) -> bytes:
    config = getattr(model, "config", None)
    if not isinstance(config, dict):
        raise TypeError(f"{type(model).__name__} has no dict 'config' of constructor arguments")
    payload = {
        "format": _FORMAT,
        "class": type(model).__name__,
        "config": json.dumps(config, default=_json_default),
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "meta": json.dumps(meta or {}, default=_json_default),
    }
    buf = io.BytesIO()
    torch.save(payload, buf)
    body = buf.getvalue()
    digest = hashlib.sha256(body).hexdigest().encode("ascii")
    return _MAGIC + digest + b"\n" + str(len(body)).encode("ascii") + b"\n" + body


def save_checkpoint(path: str | os.PathLike[str], model: nn.Module,
                    meta: dict[str, Any] | None = None) -> Path:
    """Write ``model`` (its class name, ``config`` and weights) and JSON ``meta`` to ``path``.

    Written to a temporary file in the same folder, fsynced, then ``os.replace``d, so a
    reader never sees a half-written file under ``path``. Returns the path.
    """
    return write_bytes_atomic(path, _encode(model, meta))


def _read_payload(path: Path) -> dict[str, Any]:
    data = path.read_bytes()
    if not data.startswith(_MAGIC):
        raise CorruptCheckpointError(f"{path}: not a vpopt checkpoint (bad header)")
    parts = data[len(_MAGIC):].split(b"\n", 2)
    if len(parts) != 3 or len(parts[0]) != 64 or not parts[1].isdigit():
        raise CorruptCheckpointError(f"{path}: truncated or damaged header")
    digest, length, body = parts[0].decode("ascii"), int(parts[1]), parts[2]
    if len(body) != length:
        raise CorruptCheckpointError(
            f"{path}: truncated or padded payload: expected {length} bytes, found {len(body)}")
    if hashlib.sha256(body).hexdigest() != digest:
        raise CorruptCheckpointError(f"{path}: sha256 mismatch, the payload is corrupted")
    try:
        payload = torch.load(io.BytesIO(body), map_location="cpu", weights_only=True)
    except Exception as exc:  # checksum matched, so the writer produced bad data
        raise CorruptCheckpointError(f"{path}: payload does not unpickle: {exc}") from exc
    if not isinstance(payload, dict) or payload.get("format") != _FORMAT:
        raise CorruptCheckpointError(f"{path}: unknown checkpoint format")
    return payload


def load_checkpoint(path: str | os.PathLike[str], model_cls: type[M]) -> tuple[M, dict[str, Any]]:
    """Rebuild a ``model_cls`` saved by ``save_checkpoint``; returns ``(model, meta)``.

    Raises ``FileNotFoundError`` for a missing file, ``CorruptCheckpointError`` for a
    truncated/corrupted one, and ``ValueError`` when it holds another model class.
    """
    path = Path(path)
    payload = _read_payload(path)
    if payload["class"] != model_cls.__name__:
        raise ValueError(f"{path} holds a {payload['class']}, not a {model_cls.__name__}")
    model = model_cls(**json.loads(payload["config"]))
    model.load_state_dict(payload["state_dict"])
    return model, json.loads(payload["meta"])
