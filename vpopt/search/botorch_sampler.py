"""``SphereBoTorchSampler``: the sphere search with BoTorch's model and acquisitions.

The same proposal scheme as :class:`vpopt.search.sampler.SphereGPSampler` (Sobol start
indexed by proposal index, every ``explore_every``-th trial a global step, the rest local
steps over Sobol candidates plus trust regions around the best trials), with the model and
the acquisition taken from BoTorch instead of scikit-learn and hand-written UCB:

- model: ``SingleTaskGP`` on the viewing direction's unit vector (``Zone.features``), a
  ``ScaleKernel(MaternKernel(nu=2.5))`` whose length-scale prior is the sphere GP's
  (log-normal, median 0.25 chord ~ 14 degrees, log-sd 0.75: BoTorch's default,
  ``get_covar_module_with_dim_scaled_prior`` for 3 inputs, has its median at 7.1, which
  on a unit sphere, whose chords are at most 2, is "flat"), learned Gaussian noise,
  ``Standardize`` outcomes, fitted by ``fit_gpytorch_mll`` (MAP under the priors);
- local step: ``qLogNoisyExpectedImprovement`` (noise-aware, so a lucky trial is not the
  incumbent; trials running elsewhere are its ``X_pending``), maximised over the candidate
  set and refined around the winner, as the sphere GP's UCB is;
- global step: a Thompson sample, the argmax of one joint posterior draw over Sobol
  candidates, after conditioning on running trials at their posterior mean: where the
  model is unsure, a draw is as likely to be high as low, so draws visit unexplored caps
  in proportion to their chance of holding the optimum.

It exists to be measured beside the default (``benchmarks/bench_search.py``,
``docs/search.md``); BoTorch is an optional dependency (``pip install botorch``; the
``dev`` extra has it), imported only when this sampler is made.

RNG ownership is the parent's: each proposal draws from generators seeded by
``(seed, proposal_index(trial))`` (the trial number less earlier retries); torch's
global generator is forked and seeded for the proposal, then restored, so the proposal is
a function of (seed, that index, complete trials) and the caller's torch random stream
is untouched. The fit runs on one thread so its floating-point result does not depend on
the caller's thread settings.
"""

from __future__ import annotations

import warnings
from contextlib import contextmanager
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from vpopt.search.gp import _PRIOR_MEAN, _PRIOR_SD
from vpopt.search.sampler import SphereGPSampler
from vpopt.search.space import Zone

#: The sphere GP's length-scale prior (``vpopt.search.gp``), so both models admit the
#: same features: (log-median, log-sd).
LENGTHSCALE_PRIOR = (float(_PRIOR_MEAN[1]), float(_PRIOR_SD[1]))
MC_SAMPLES = 128


def _require_botorch() -> None:
    try:
        import botorch  # noqa: F401
    except ImportError as exc:  # an optional dependency: say how to get it
        raise ValueError("sampler 'sphere-botorch' needs BoTorch: pip install "
                         "'botorch>=0.18,<0.19' (or the project's dev extra)") from exc


@contextmanager
def _torch_scope(seed: int) -> Any:
    import torch

    threads = torch.get_num_threads()
    with torch.random.fork_rng(), threadpool_limits(1), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # BoTorch's input-scaling and fit chatter
        torch.set_num_threads(1)
        torch.manual_seed(seed)
        try:
            yield torch
        finally:
            torch.set_num_threads(threads)


def fit_model(zone: Zone, x: np.ndarray, y: np.ndarray) -> Any:
    """A fitted BoTorch ``SingleTaskGP`` of trial values ``y`` at viewpoints ``x``."""
    import torch
    from botorch.fit import fit_gpytorch_mll
    from botorch.models import SingleTaskGP
    from botorch.models.transforms import Standardize
    from gpytorch.kernels import MaternKernel, ScaleKernel
    from gpytorch.mlls import ExactMarginalLogLikelihood
    from gpytorch.priors import LogNormalPrior

    train_x = torch.as_tensor(zone.features(x), dtype=torch.float64)
    train_y = torch.as_tensor(np.asarray(y, dtype=float).reshape(-1, 1), dtype=torch.float64)
    kernel = ScaleKernel(MaternKernel(nu=2.5, lengthscale_prior=LogNormalPrior(
        *LENGTHSCALE_PRIOR)))
    model = SingleTaskGP(train_x, train_y, covar_module=kernel,
                         outcome_transform=Standardize(m=1))
    fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
    return model


class SphereBoTorchSampler(SphereGPSampler):
    """:class:`SphereGPSampler`'s scheme with BoTorch's GP, qLogNEI and Thompson steps.

    Same arguments as the parent; ``acquisition`` and ``ucb_beta`` are unused (the local
    step is always qLogNEI) and ``explore_lengthscale`` too (the global step is a
    Thompson draw of the fitted model).
    """

    def __init__(self, **kwargs: Any) -> None:
        _require_botorch()
        super().__init__(**kwargs)

    def _global_step(self, zone: Zone, x: np.ndarray, y: np.ndarray, running: np.ndarray,
                     rng: np.random.Generator) -> np.ndarray:
        cands = zone.qmc(self._n_candidates, int(rng.integers(2**31)))
        with _torch_scope(int(rng.integers(2**31))) as torch:
            model = fit_model(zone, x, y)
            if len(running):
                pending = torch.as_tensor(zone.features(running), dtype=torch.float64)
                believed = model.posterior(pending).mean.detach()
                model = model.condition_on_observations(pending, believed)
            feats = torch.as_tensor(zone.features(cands), dtype=torch.float64)
            with torch.no_grad():
                draw = model.posterior(feats).rsample().reshape(-1)
        return cands[int(torch.argmax(draw))]

    def _local_step(self, zone: Zone, x: np.ndarray, y: np.ndarray, running: np.ndarray,
                    rng: np.random.Generator) -> np.ndarray:
        from botorch.acquisition import qLogNoisyExpectedImprovement
        from botorch.sampling import SobolQMCNormalSampler

        with _torch_scope(int(rng.integers(2**31))) as torch:
            model = fit_model(zone, x, y)
            train = torch.as_tensor(zone.features(x), dtype=torch.float64)
            with torch.no_grad():
                fitted = model.posterior(train).mean.reshape(-1).numpy()
            pending = (torch.as_tensor(zone.features(running), dtype=torch.float64)
                       if len(running) else None)
            acq = qLogNoisyExpectedImprovement(
                model, X_baseline=train, X_pending=pending,
                sampler=SobolQMCNormalSampler(torch.Size([MC_SAMPLES]),
                                              seed=int(rng.integers(2**31))))

            def score(points: np.ndarray) -> np.ndarray:
                feats = torch.as_tensor(zone.features(points), dtype=torch.float64)
                with torch.no_grad():
                    return acq(feats.unsqueeze(1)).numpy()

            cands = self._candidates(zone, x, y, fitted, rng)
            first = cands[int(np.argmax(score(cands)))]
            local = self._refinements(zone, first, rng)
            return local[int(np.argmax(score(local)))]
