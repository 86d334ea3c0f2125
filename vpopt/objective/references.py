"""Reference totals that give a score its scale: zero actions, an oracle, an image-blind agent.

All three are viewpoint-independent (none of them looks at the image), so they are computed
once per (scene, controller budget, objective version) and cached under ``runs_dir/references``:

In a scene with target regions each is over the scene's held-out targets (the episodes a
run's logged evaluations use; the blind controller's fitness is seed 0's fitness set),
``vpopt.scene.task.episode_targets``.

- ``zero``: the arm never moves; mean episode total over the scene's targets.
- ``oracle``: each frame steps straight at the true target, ``clip(x_target - x_tip)``.
- ``blind``: a controller trained by the same CMA-ES budget on a constant input (it can
  learn one fixed displacement per frame, the best guess without seeing the target); its
  value is the top-quartile mean of its logged evaluation rewards, like a run's score.

``normalise(score)`` maps blind to 0 and oracle to 1.
"""

from __future__ import annotations

import fcntl
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from vpopt.objective import cmaes
from vpopt.objective.budget import Budget
from vpopt.objective.cache import load_json, run_key, save_json
from vpopt.objective.lockstep import evaluator_pair
from vpopt.objective.result import top_quartile_mean
from vpopt.scene.config import SceneConfig
from vpopt.scene.env import ReachEnv
from vpopt.scene.task import episode_targets
from vpopt.scene.viewpoint import Viewpoint

N_PARAMS = 867
_CMA_FIELDS = ("generations", "popsize", "sigma0", "eval_every")


def scripted_total(scene: SceneConfig, oracle: bool) -> float:
    """Mean episode total over the evaluation targets for the oracle (or the
    zero-action) policy."""
    totals = []
    with ReachEnv(Viewpoint(0.0, 45.0), scene) as env:
        for target in episode_targets(scene, 0).evaluation:
            env.start_episode(target)
            total = 0.0
            for _ in range(scene.episode_frames):
                action = np.clip(env.target - env.tip, -scene.max_step, scene.max_step)
                env.apply(action if oracle else np.zeros(3))
                total += env.reward()
            totals.append(total)
    return float(np.mean(totals))


def blind_total(scene: SceneConfig, budget: Budget, state_path: Path | None = None) -> float:
    """The image-blind controller's score; its CMA-ES state is checkpointed at
    ``state_path`` (if given), so a killed computation resumes."""
    with evaluator_pair(Viewpoint(0.0, 45.0), scene, None, None, episode_targets(scene, 0),
                        budget.popsize, blind=True) as (ev, held):
        state = cmaes.train(cmaes.real_fitness(ev.evaluate), held.evaluate, N_PARAMS, budget,
                            np.random.SeedSequence(0), state_path)
    return top_quartile_mean([r for _, r in state.curve])


@contextmanager
def _exclusive(lock_path: Path) -> Iterator[None]:
    """An exclusive ``flock`` on ``lock_path``: one process computes, the others wait."""
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    with open(lock_path, "a+b") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def references(scene: SceneConfig, budget: Budget, runs_dir: Path, version: str
               ) -> dict[str, float]:
    """``{"zero", "oracle", "blind"}`` for this scene and budget, computed once and cached
    under a key holding the objective's declared ``version``.

    Workers that miss the cache queue on a lock file, so the (at large budgets, long) blind
    controller is trained by one process while the others wait and then read its result.
    """
    cma = {k: getattr(budget, k) for k in _CMA_FIELDS}
    key = run_key({"scene": scene.result_dict(), "cma": cma, "code": version})
    folder = Path(runs_dir) / "references"
    path = folder / f"{key}.json"
    cached = load_json(path)
    if cached is not None:
        return cached
    with _exclusive(folder / f"{key}.lock"):
        cached = load_json(path)  # computed by another process while this one waited
        if cached is not None:
            return cached
        refs = {"zero": scripted_total(scene, oracle=False),
                "oracle": scripted_total(scene, oracle=True),
                "blind": blind_total(scene, budget, folder / f"{key}.cma.pkl")}
        save_json(path, refs)
    return refs


def normalise(score: float, refs: dict[str, float]) -> float | None:
    """0 for the image-blind controller, 1 for the oracle; ``None`` if they coincide."""
    span = refs["oracle"] - refs["blind"]
    return None if abs(span) < 1e-9 else (score - refs["blind"]) / span
