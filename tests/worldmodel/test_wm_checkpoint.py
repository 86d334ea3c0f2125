"""Checksummed, atomic checkpoints: round trip, truncation, corruption, wrong class."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vpopt.worldmodel import (
    MDRNN,
    VAE,
    Controller,
    CorruptCheckpointError,
    load_checkpoint,
    save_checkpoint,
)


@pytest.mark.parametrize("make", [lambda: VAE(latent_dim=8),
                                  lambda: MDRNN(latent_dim=4, hidden=16, n_gaussians=2),
                                  lambda: Controller(max_step=0.03)])
def test_round_trip_keeps_weights_config_and_meta(tmp_path, make):
    torch.manual_seed(0)
    model = make()
    meta = {"seed": 3, "loss": np.float32(1.5), "curve": np.arange(3), "name": "x"}
    path = save_checkpoint(tmp_path / "sub" / "model.ckpt", model, meta)
    loaded, meta_back = load_checkpoint(path, type(model))
    assert loaded.config == model.config
    assert meta_back == {"seed": 3, "loss": 1.5, "curve": [0, 1, 2], "name": "x"}
    for k, v in model.state_dict().items():
        assert torch.equal(v, loaded.state_dict()[k])
    assert [p.name for p in path.parent.iterdir()] == ["model.ckpt"]  # no temp file left


def test_overwrite_is_atomic_replacement(tmp_path):
    path = tmp_path / "c.ckpt"
    save_checkpoint(path, Controller(max_step=0.05), {"gen": 1})
    save_checkpoint(path, Controller(max_step=0.05), {"gen": 2})
    assert load_checkpoint(path, Controller)[1] == {"gen": 2}
    assert len(list(tmp_path.iterdir())) == 1


def test_truncated_or_corrupted_file_raises(tmp_path):
    path = save_checkpoint(tmp_path / "c.ckpt", Controller(max_step=0.05), {"gen": 1})
    data = path.read_bytes()
    for bad, why in [(data[: len(data) // 2], "truncated"), (data[:20], "truncated"),
                     (b"", "bad header"), (b"PK\x03\x04 some zip", "bad header")]:
        path.write_bytes(bad)
        with pytest.raises(CorruptCheckpointError, match=why):
            load_checkpoint(path, Controller)
    flipped = bytearray(data)
    flipped[-10] ^= 0xFF
    path.write_bytes(bytes(flipped))
    with pytest.raises(CorruptCheckpointError, match="sha256"):
        load_checkpoint(path, Controller)


def test_wrong_class_and_unserialisable_meta(tmp_path):
    path = save_checkpoint(tmp_path / "c.ckpt", Controller(max_step=0.05))
    with pytest.raises(ValueError, match="holds a Controller") as info:
        load_checkpoint(path, VAE)
    assert not isinstance(info.value, CorruptCheckpointError)
    with pytest.raises(TypeError, match="JSON"):
        save_checkpoint(tmp_path / "d.ckpt", Controller(max_step=0.05), {"f": object()})
    assert not (tmp_path / "d.ckpt").exists()
    with pytest.raises(FileNotFoundError):
        load_checkpoint(tmp_path / "missing.ckpt", Controller)
