from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env
from PIL import Image

from vpopt.cli import main


def test_gymnasium_check_env_passes():
    env = gym.make("vpopt.scene.gym_env:vpopt/Reach-v0", theta=45, phi=30)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert obs.shape == (64, 64, 3) and obs.dtype == np.uint8
    steps = 0
    truncated = False
    while not truncated:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert not terminated and reward < 0
        steps += 1
    assert steps == 50
    env.close()


def test_render_one_viewpoint(tmp_path):
    out = tmp_path / "view.png"
    assert main(["render", "--theta", "90", "--phi", "30", "--size", "96", "-o", str(out)]) == 0
    assert Image.open(out).size == (96, 96)


def test_render_paper_grid(tmp_path):
    out = tmp_path / "grid.png"
    assert main(["render", "--paper-grid", "-o", str(out)]) == 0
    assert Image.open(out).size[0] > 300


def test_cli_bad_tilt_exits_nonzero_with_message(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "vpopt.cli", "render", "--theta", "0", "--phi", "120",
         "-o", str(tmp_path / "x.png")],
        capture_output=True, text=True,
    )
    assert proc.returncode == 2
    assert "phi (tilt) must be in (0, 90] degrees, got 120.0" in proc.stderr
    assert not (tmp_path / "x.png").exists()
