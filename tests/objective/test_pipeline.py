from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vpopt.objective import cmaes, evaluate
from vpopt.objective.budget import get_budget
from vpopt.objective.lockstep import PopulationEvaluator
from vpopt.scene import SceneConfig, Viewpoint

SMOKE_STAGES = ("data.npz", "vae.ckpt", "mdrnn.ckpt", "cma.pkl", "result.json")


@pytest.mark.slow  # real pipeline runs (10-100 s each on 2 cores)
def test_smoke_evaluation_end_to_end(smoke_result, smoke):
    r = smoke_result
    assert len(r.curve) == smoke.n_logged
    assert [g for g, _ in r.curve] == [2, 4, 6]
    assert r.score == pytest.approx(max(rw for _, rw in r.curve))  # top ceil(3/4) = 1 value
    assert r.references["oracle"] > r.references["blind"] > r.references["zero"]
    assert r.normalised_score == pytest.approx(
        (r.score - r.references["blind"]) / (r.references["oracle"] - r.references["blind"]))
    assert 0.0 <= r.probe["corner_accuracy"] <= 1.0 and r.probe["chance"] == 0.25
    assert set(r.timings) == {"data", "vae", "mdrnn", "controller"}
    assert r.budget["name"] == "smoke" and r.seed == 0
    for name in SMOKE_STAGES:
        assert (Path(r.run_dir) / name).exists()


@pytest.mark.slow  # real pipeline runs (10-100 s each on 2 cores)
def test_second_call_hits_the_cache(smoke_result, runs_dir, smoke, view, scene):
    again = evaluate(view, 0, smoke, runs_dir, scene)
    assert again.cached
    assert again.score == smoke_result.score and again.curve == smoke_result.curve


@pytest.mark.slow  # real pipeline runs (10-100 s each on 2 cores)
def test_same_seed_same_score_in_a_fresh_cache(smoke_result, tmp_path, smoke, view, scene):
    fresh = evaluate(view, 0, smoke, tmp_path, scene)
    assert not fresh.cached
    assert fresh.score == smoke_result.score  # bit for bit
    assert fresh.curve == smoke_result.curve


@pytest.mark.slow  # real pipeline runs (10-100 s each on 2 cores)
def test_truncated_checkpoint_is_detected_and_redone(smoke_result, tmp_path, smoke, view, scene):
    first = evaluate(view, 1, smoke, tmp_path, scene)
    run_dir = Path(first.run_dir)
    vae = run_dir / "vae.ckpt"
    vae.write_bytes(vae.read_bytes()[: vae.stat().st_size // 2])
    (run_dir / "result.json").unlink()
    from vpopt.worldmodel.checkpoint import CorruptCheckpointError, load_checkpoint
    from vpopt.worldmodel.vae import VAE

    with pytest.raises(CorruptCheckpointError):
        load_checkpoint(vae, VAE)
    redone = evaluate(view, 1, smoke, tmp_path, scene)
    assert redone.score == first.score
    load_checkpoint(vae, VAE)  # rewritten whole


KILL_SCRIPT = """
import sys
from vpopt.objective import evaluate
from vpopt.objective.budget import get_budget
from vpopt.scene import Viewpoint
b = get_budget("smoke", generations=14, checkpoint_every=2)
r = evaluate(Viewpoint(45, 45), 3, b, sys.argv[1])
print("SCORE", repr(r.score))
"""


def _score_of(proc_out: str) -> float:
    line = [x for x in proc_out.splitlines() if x.startswith("SCORE")][-1]
    return float(line.split()[1])


@pytest.mark.slow  # real pipeline runs (10-100 s each on 2 cores)
def test_run_killed_in_controller_stage_resumes_with_same_score(tmp_path):
    killed_dir, clean_dir = tmp_path / "killed", tmp_path / "clean"
    cmd = [sys.executable, "-c", KILL_SCRIPT]
    proc = subprocess.Popen([*cmd, str(killed_dir)], stdout=subprocess.PIPE, text=True)
    deadline = time.time() + 120

    def checkpoint():
        # the state file and its digest sidecar land one after the other: wait for both
        paths = list(killed_dir.glob("*/cma.pkl"))
        return cmaes.load_state(paths[0]) if paths else None

    while checkpoint() is None:
        assert proc.poll() is None and time.time() < deadline, "run ended before the CMA stage"
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    state = checkpoint()
    assert state is not None and 0 < state.generation < 14
    resumed = subprocess.run([*cmd, str(killed_dir)], capture_output=True, text=True, check=True)
    clean = subprocess.run([*cmd, str(clean_dir)], capture_output=True, text=True, check=True)
    assert _score_of(resumed.stdout) == _score_of(clean.stdout)


def test_lockstep_equals_one_at_a_time():
    import torch

    from vpopt.worldmodel.mdrnn import MDRNN
    from vpopt.worldmodel.vae import VAE

    torch.manual_seed(0)
    vae, mdrnn = VAE().eval(), MDRNN().eval()
    scene = SceneConfig(target_corners=("near_left", "far_right"))
    params = np.random.default_rng(0).normal(0, 0.3, (3, 867))
    with PopulationEvaluator(Viewpoint(45, 30), scene, vae, mdrnn.cell(),
                             scene.target_corners, 3) as ev:
        batched = ev.evaluate(params)
        naive = ev.evaluate_naive(params)
    assert batched.shape == (3, 2)
    np.testing.assert_allclose(batched, naive, rtol=1e-5, atol=1e-4)


@pytest.mark.slow  # real pipeline runs (10-100 s each on 2 cores)
def test_cmaes_improves_the_logged_reward_on_the_scene():
    scene = SceneConfig()
    budget = get_budget("smoke", generations=24, popsize=6, eval_every=4)
    state_before = np.random.get_state()[1].copy()
    with PopulationEvaluator(Viewpoint(0, 45), scene, None, None, scene.target_corners, 6,
                             blind=True) as ev:
        state = cmaes.train(cmaes.real_fitness(ev.evaluate), ev.evaluate, 867, budget,
                            np.random.SeedSequence(5))
    rewards = [r for _, r in state.curve]
    assert len(rewards) == 6
    assert max(rewards[-2:]) > rewards[0] + 0.5
    assert np.array_equal(np.random.get_state()[1], state_before)  # global RNG untouched


def test_bad_seed_is_rejected(tmp_path, smoke, view):
    with pytest.raises(ValueError, match="seed must be a non-negative integer, got -1"):
        evaluate(view, -1, smoke, tmp_path)


def test_cli_evaluate_json_and_bad_input(tmp_path):
    bad = subprocess.run([sys.executable, "-m", "vpopt.cli", "evaluate", "--theta", "0",
                          "--phi", "0", "--budget", "smoke", "--runs-dir", str(tmp_path)],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "phi (tilt) must be in (0, 90]" in bad.stderr
    bad = subprocess.run([sys.executable, "-m", "vpopt.cli", "evaluate", "--theta", "0",
                          "--phi", "30", "--set", "popsize=1", "--runs-dir", str(tmp_path)],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "popsize" in bad.stderr
