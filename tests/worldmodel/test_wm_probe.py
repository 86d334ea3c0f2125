"""Latent probes: far above chance when the latent encodes the class, at chance on noise."""

from __future__ import annotations

import numpy as np
import pytest

from vpopt.worldmodel import probe_latents


def _encoded(n, seed):
    """Latents whose first 4 dims are the corner one-hot and next 3 the tip, plus noise."""
    rng = np.random.default_rng(seed)
    corners = np.arange(n) % 4
    tips = rng.uniform(-1, 1, (n, 3))
    z = rng.normal(scale=0.5, size=(n, 32))
    z[:, :4] += 2.0 * np.eye(4)[corners]
    z[:, 4:7] += 2.0 * tips
    return z, corners, tips


def test_probe_reads_encoded_class_and_tip():
    out = probe_latents(*_encoded(400, 0), *_encoded(200, 1))
    assert out["chance"] == 0.25 and out["n_train"] == 400 and out["n_heldout"] == 200
    assert out["corner_accuracy"] > 0.9
    assert out["tip_r2"] > 0.6


def test_probe_is_at_chance_on_noise():
    rng = np.random.default_rng(2)
    def noise(n):
        return rng.normal(size=(n, 32)), rng.integers(0, 4, n), rng.normal(size=(n, 3))
    out = probe_latents(*noise(600), *noise(600))
    assert abs(out["corner_accuracy"] - 0.25) < 0.07
    assert out["tip_r2"] < 0.05


def test_probe_accepts_rollout_shapes():
    z, c, t = _encoded(8 * 5, 3)
    order = np.argsort(np.arange(40) % 8, kind="stable")  # group frames by rollout
    z, t = z[order].reshape(8, 5, 32), t[order].reshape(8, 5, 3)
    corners = c[order].reshape(8, 5)[:, 0]
    out = probe_latents(z, corners, t, z, corners, t)
    assert out["n_train"] == 40 and out["corner_accuracy"] > 0.9


def test_probe_missing_class_is_a_clear_error():
    z, c, t = _encoded(100, 4)
    keep = c != 3
    with pytest.raises(ValueError, match=r"corner class\(es\) \[3\]"):
        probe_latents(z[keep], c[keep], t[keep], z, c, t)
    with pytest.raises(ValueError, match="outside"):
        probe_latents(z, c + 1, t, z, c, t)
    with pytest.raises(ValueError, match="same frames"):
        probe_latents(z, c[:-1], t, z, c, t)
    out = probe_latents(z[keep], c[keep], t[keep], z[keep], c[keep], t[keep], n_classes=None)
    assert out["chance"] == pytest.approx(1 / 3)


def test_pixel_probe_reads_a_corner_the_frames_show_and_not_one_they_hide(painted):
    from vpopt.worldmodel.probe import probe_pixels

    shown = probe_pixels(*painted(40, 0), *painted(12, 1), components=16)
    assert shown["corner_accuracy"] == 1.0 and shown["chance"] == 0.25
    assert (shown["n_train"], shown["n_heldout"], shown["components"]) == (160, 48, 16)
    hidden = probe_pixels(*painted(40, 0, False), *painted(40, 1, False), components=16)
    assert hidden["corner_accuracy"] < 0.45  # chance 0.25; 160 held-out frames
    with pytest.raises(ValueError, match="do not describe the same"):
        probe_pixels(*painted(8, 0), painted(4, 1)[0], np.arange(3))
