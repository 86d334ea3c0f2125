"""Named compute budgets for one evaluation of f(theta, phi).

``paper`` carries the paper's numbers (Table II: VAE 200 epochs, MDN-RNN 60, controller
10,000 generations, learning rate 0.001, plateau halving after 5 epochs, stop after 30);
where the paper is silent (data size, population, batch sizes) the choice is documented on
the field. ``standard`` is the largest budget a study on this 2-core machine affords (about
5 minutes a run), ``quick`` a few minutes per run, ``smoke`` seconds, for tests.
A study file overrides any field by name; a budget whose numbers differ from its preset
records ``name="<preset>+custom"`` so nothing labelled ``paper`` runs with other numbers.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from vpopt.config import doc, replace_checked

CONTROLLER_TRAINING = ("real", "dream")
#: where CMA-ES starts; repeated from ``vpopt.objective.warmstart.INITS`` (no torch import)
CONTROLLER_INITS = ("zero", "reward_model")
#: what a VAE's latent corner accuracy is judged against (``Budget.probe_reference``)
PROBE_REFERENCES = ("none", "pixels")
#: what a VAE probe miss costs (``Budget.vae_miss_rule``; vpopt/objective/vae_attempts.py)
VAE_MISS_RULES = ("retry", "record")
#: the settings ``vpopt.worldmodel.compute`` resolves, repeated so that reading a budget
#: (every CLI's --help) does not import torch; a test checks the two agree
DEVICES = ("auto", "cpu", "cuda")
PRECISIONS = ("auto", "fp32", "bf16")
#: repeated from ``vpopt.worldmodel.vae.KERNELS`` (no torch import); a test checks they agree
VAE_KERNELS = ("reference", "fast")


@dataclass(frozen=True)
class Budget:
    """Every knob of one run that costs time. Field docs are the CLI/study-file help."""

    name: str = doc(
        "preset this budget came from (paper, quick, standard, decision, smoke; '+custom' "
        "if changed)")
    rollouts: int = doc("random-policy rollouts collected for VAE/MDN-RNN data (50 frames each)")
    heldout_fraction: float = doc("fraction of rollouts held out for early stopping", default=0.15)
    vae_epochs: int = doc("maximum VAE epochs (paper Table II: 200)", default=200)
    vae_lr: float = doc("VAE Adam learning rate (paper: 1e-3)", default=1e-3)
    vae_kl_tolerance: float = doc(
        "free nats per latent dim in the VAE's KL term (World Models' kl_tolerance, 0.5); "
        "0 is the plain ELBO, which collapsed to the mean image here",
        default=0.5,
    )
    vae_batch: int = doc("VAE minibatch size", default=32)
    mdrnn_epochs: int = doc("maximum MDN-RNN epochs (paper Table II: 60)", default=60)
    mdrnn_lr: float = doc("MDN-RNN Adam learning rate (paper: 1e-3)", default=1e-3)
    mdrnn_batch: int = doc("MDN-RNN minibatch of 32-step sequences", default=16)
    seq_len: int = doc("MDN-RNN training sequence length (paper: 32)", default=32)
    lr_patience: int = doc("epochs without held-out improvement before halving lr", default=5)
    stop_patience: int = doc("epochs without held-out improvement before stopping", default=30)
    generations: int = doc("CMA-ES generations (paper: 10,000)", default=10_000)
    popsize: int = doc("CMA-ES population (pycma default for 867 parameters is 24)", default=24)
    sigma0: float = doc("CMA-ES initial step size (paper: 0.1)", default=0.1)
    eval_every: int = doc("log the best candidate's evaluation reward every N gens", default=5)
    checkpoint_every: int = doc("save the CMA-ES state every N generations", default=50)
    check_collapse: bool = doc(
        "stop with VAECollapseError if the VAE's decoder is dead (off only for smoke runs, "
        "whose one epoch is too short to judge)",
        default=True,
    )
    probe_min_accuracy: float = doc(
        "retrain a VAE whose latents give the target's corner (held-out latent probe, "
        "chance 0.25) below this accuracy, as a collapsed one is; if every attempt misses, "
        "the run keeps the latest (vpopt/objective/vae_attempts.py). 0: never",
        default=0.0,
    )
    probe_reference: str = doc(
        "what probe_min_accuracy is judged against: none (the accuracy itself) or pixels "
        "(probe_min_accuracy times what a linear probe on the same frames' pixels reads, "
        "so a view that hides the target is not retrained for what it cannot show; "
        "vpopt.worldmodel.probe.probe_pixels)",
        default="none",
    )
    vae_miss_rule: str = doc(
        "what a VAE whose probe missed the target costs: retry (retrain it, as a collapsed "
        "one is; decision) or record (keep it and record the miss: only a collapse is "
        "retrained; perception)", default="retry")
    vae_attempts: int = doc(
        "VAE trainings a run may try: a collapsed VAE (or one whose probe missed the "
        "target) is retrained from the next derived seed; if all collapse the run is "
        "kept, scored as image-blind, status 'collapsed'",
        default=3,
    )
    mdrnn_reward_weight: float = doc(
        "weight of the reward term in the MDN-RNN loss (paper and World Models: 1); a dream "
        "needs more, since beside the 32-d mixture likelihood an unweighted reward error "
        "is too small to shape the LSTM",
        default=1.0,
    )
    controller_training: str = doc(
        "real: CMA-ES fitness from episodes in the PyBullet scene (the paper); dream: "
        "from episodes rolled out inside the MDN-RNN (World Models' 'learning inside a "
        "dream'). Logged evaluations always run in the real scene",
        default="real",
    )
    dream_temperature: float = doc(
        "temperature of the MDN-RNN's mixture when dreaming (0: the likeliest component's "
        "mean, no sampling)",
        default=1.0,
    )
    dream_rollouts: int = doc("dream episodes per corner per candidate (averaged)", default=2)
    dream_check_every: int = doc(
        "every N generations, rank one population in the dream and in the real scene "
        "(Spearman) to check the dream still orders candidates as reality does",
        default=50,
    )
    dream_min_spearman: float = doc(
        "if a check's Spearman correlation falls below this, the remaining generations "
        "train in the real scene (recorded in the result)",
        default=0.5,
    )
    controller_init: str = doc(
        "where CMA-ES starts: zero (the paper) or reward_model: the greedy controller of a "
        "ridge regression of each random-rollout frame's observed reward change on the "
        "action times the controller's input (vpopt/objective/warmstart.py); uses only "
        "what the agent observes",
        default="zero",
    )
    init_ridge: float = doc("ridge penalty of the reward_model fit", default=1.0)
    device: str = doc("where networks run: auto (CUDA if present), cpu, cuda", default="auto")
    precision: str = doc(
        "inference arithmetic (frame encoding, dreams): auto (bf16 on CUDA or a CPU with "
        "AMX/AVX512-BF16, else fp32), fp32, bf16. Results record the resolved value; it "
        "is part of the run's cache key",
        default="auto",
    )
    train_precision: str = doc(
        "VAE training arithmetic: fp32 or bf16. fp32 by default: bf16 trained 1.2x faster "
        "here but ended 3% worse on held-out loss (benchmarks/bench_training.py)",
        default="fp32",
    )
    vae_kernels: str = doc(
        "how VAE training computes: reference (every committed run before the decision "
        "budget) or fast (the same model and parameters: the decoder's transposed "
        "convolutions as a matrix product and sub-pixel convolutions, channels_last, "
        "fused Adam; 2.5x the images/s at batch 128 on the Xeon, benchmarks/"
        "bench_training.py; equal to rounding, not bit for bit)",
        default="reference",
    )
    vae_ramp_epoch: int = doc(
        "from this VAE epoch on (1-based), minibatches of vae_ramp_batch at vae_ramp_lr; 0: "
        "no ramp. Small batches first: the VAE leaves the mean image after a number of "
        "steps, not images; large ones later train faster per second",
        default=0,
    )
    vae_ramp_batch: int = doc("the VAE minibatch after the ramp", default=128)
    vae_ramp_lr: float = doc("the VAE learning rate after the ramp (plateau halvings "
                             "before it carry over)", default=3e-3)

    def __post_init__(self) -> None:
        for key in ("rollouts", "vae_epochs", "mdrnn_epochs", "generations", "popsize",
                    "eval_every", "checkpoint_every", "vae_batch", "mdrnn_batch", "seq_len"):
            value = getattr(self, key)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"budget.{key} must be a positive integer, got {value!r}")
        if self.popsize < 2:
            raise ValueError(f"budget.popsize must be >= 2, got {self.popsize!r}")
        if not 0.0 < self.heldout_fraction < 0.9:
            raise ValueError(
                f"budget.heldout_fraction must be in (0, 0.9), got {self.heldout_fraction!r}"
            )
        if self.rollouts < 8:
            raise ValueError(f"budget.rollouts must be >= 8 (two per corner), got {self.rollouts}")
        if not 0.0 <= self.vae_kl_tolerance <= 10.0:
            raise ValueError(
                f"budget.vae_kl_tolerance must be in [0, 10], got {self.vae_kl_tolerance!r}"
            )
        for key in ("vae_lr", "mdrnn_lr", "sigma0"):
            if not getattr(self, key) > 0:
                raise ValueError(f"budget.{key} must be > 0, got {getattr(self, key)!r}")
        if self.controller_training not in CONTROLLER_TRAINING:
            raise ValueError(f"budget.controller_training must be one of "
                             f"{', '.join(CONTROLLER_TRAINING)}, got {self.controller_training!r}")
        if not 0.0 <= self.dream_temperature <= 5.0:
            raise ValueError(
                f"budget.dream_temperature must be in [0, 5], got {self.dream_temperature!r}")
        if not -1.0 <= self.dream_min_spearman <= 1.0:
            raise ValueError(
                f"budget.dream_min_spearman must be in [-1, 1], got {self.dream_min_spearman!r}")
        for key in ("dream_rollouts", "dream_check_every", "vae_attempts"):
            value = getattr(self, key)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"budget.{key} must be a positive integer, got {value!r}")
        if not 0.0 < self.mdrnn_reward_weight <= 1e4:
            raise ValueError(
                f"budget.mdrnn_reward_weight must be in (0, 1e4], got {self.mdrnn_reward_weight!r}")
        if self.controller_init not in CONTROLLER_INITS:
            raise ValueError(f"budget.controller_init must be one of "
                             f"{', '.join(CONTROLLER_INITS)}, got {self.controller_init!r}")
        if not 0.0 <= self.probe_min_accuracy <= 1.0:
            raise ValueError(f"budget.probe_min_accuracy must be in [0, 1] (an accuracy), "
                             f"got {self.probe_min_accuracy!r}")
        if self.vae_miss_rule not in VAE_MISS_RULES:
            raise ValueError(f"budget.vae_miss_rule must be one of {', '.join(VAE_MISS_RULES)}"
                             f", got {self.vae_miss_rule!r}")
        if self.probe_reference not in PROBE_REFERENCES:
            raise ValueError(f"budget.probe_reference must be one of "
                             f"{', '.join(PROBE_REFERENCES)}, got {self.probe_reference!r}")
        if not 0.0 < self.init_ridge <= 1e6:
            raise ValueError(f"budget.init_ridge must be in (0, 1e6], got {self.init_ridge!r}")
        if self.device not in DEVICES:
            raise ValueError(f"budget.device must be one of {', '.join(DEVICES)}, "
                             f"got {self.device!r}")
        if self.train_precision not in ("fp32", "bf16"):
            raise ValueError(f"budget.train_precision must be fp32 or bf16, "
                             f"got {self.train_precision!r}")
        if isinstance(self.vae_ramp_epoch, bool) or not isinstance(self.vae_ramp_epoch, int) \
                or not 0 <= self.vae_ramp_epoch <= self.vae_epochs:
            raise ValueError(f"budget.vae_ramp_epoch must be 0 (no ramp) or an epoch from 1 to "
                             f"budget.vae_epochs = {self.vae_epochs}, got "
                             f"{self.vae_ramp_epoch!r}: a ramp after the last epoch never starts")
        if not isinstance(self.vae_ramp_batch, int) or self.vae_ramp_batch < 1:
            raise ValueError(f"budget.vae_ramp_batch must be a positive integer, "
                             f"got {self.vae_ramp_batch!r}")
        if not self.vae_ramp_lr > 0:
            raise ValueError(f"budget.vae_ramp_lr must be > 0, got {self.vae_ramp_lr!r}")
        if self.vae_kernels not in VAE_KERNELS:
            raise ValueError(f"budget.vae_kernels must be one of {', '.join(VAE_KERNELS)}, "
                             f"got {self.vae_kernels!r}")
        if self.precision not in PRECISIONS:
            raise ValueError(f"budget.precision must be one of {', '.join(PRECISIONS)}, "
                             f"got {self.precision!r}")
        if self.eval_every > self.generations:
            raise ValueError(
                f"budget.eval_every ({self.eval_every}) exceeds generations ({self.generations})"
            )

    def to_dict(self) -> dict[str, Any]:
        """The budget for run keys and records: every field of ``KEYED_ALWAYS``, and a
        later field only where it is not at its default (the scene's rule,
        ``vpopt.scene.config``), so adding a field keeps every committed run's key. A new
        field's default must therefore reproduce the runs made before it existed."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if f.name in KEYED_ALWAYS or getattr(self, f.name) != getattr(_DEFAULT, f.name)}

    def check_data(self, episode_frames: int, n_targets: int) -> None:
        """Refuse a budget whose batches cannot be filled from its own data, naming the
        field: the training rollouts are at least ``rollouts - held-out rollouts`` (the
        split keeps ``round(heldout_fraction * n)`` of each target's, at least one)."""
        if self.seq_len > episode_frames:
            raise ValueError(f"budget.seq_len ({self.seq_len}) exceeds the scene's "
                             f"{episode_frames} frames an episode")
        train = self.min_train_rollouts(n_targets)
        frames, windows = train * episode_frames, train * (episode_frames - self.seq_len + 1)
        ramp = self.vae_ramp_batch if self.vae_ramp_epoch else 0
        if max(self.vae_batch, ramp) > frames:
            key = "vae_batch" if self.vae_batch > frames else "vae_ramp_batch"
            raise ValueError(f"budget.{key} ({getattr(self, key)}) exceeds the {frames} "
                             f"training frames of budget.rollouts = {self.rollouts} after "
                             f"the held-out split; allowed: 1 to {frames}")
        if self.mdrnn_batch > windows:
            raise ValueError(f"budget.mdrnn_batch ({self.mdrnn_batch}) exceeds the "
                             f"{windows} training sequences of budget.rollouts = "
                             f"{self.rollouts} after the held-out split; allowed: 1 to "
                             f"{windows}")

    def min_train_rollouts(self, n_targets: int) -> int:
        """A lower bound on the training rollouts (``split_rollouts``'s rule, the
        rollouts spread over ``n_targets`` as evenly as ``collect`` does)."""
        base, extra = divmod(self.rollouts, n_targets)
        sizes = [base + (i < extra) for i in range(n_targets)]
        return sum(n - min(n - 1, max(1, round(n * self.heldout_fraction)))
                   for n in sizes if n > 0)

    @property
    def n_logged(self) -> int:
        """Number of logged evaluation rewards (paper: 10,000 / 5 = 2,000)."""
        return self.generations // self.eval_every


#: The fields every committed run's key carries: always in ``Budget.to_dict``. A field
#: added after them is written only when it is not at its default; do not add it here.
KEYED_ALWAYS = (
    "name", "rollouts", "heldout_fraction", "vae_epochs", "vae_lr", "vae_kl_tolerance",
    "vae_batch", "mdrnn_epochs", "mdrnn_lr", "mdrnn_batch", "seq_len", "lr_patience",
    "stop_patience", "generations", "popsize", "sigma0", "eval_every", "checkpoint_every",
    "check_collapse", "probe_min_accuracy", "vae_attempts", "mdrnn_reward_weight",
    "controller_training", "dream_temperature", "dream_rollouts", "dream_check_every",
    "dream_min_spearman", "controller_init", "init_ridge", "device", "precision",
    "train_precision")
_DEFAULT = Budget(name="default", rollouts=100)

PRESETS: dict[str, Budget] = {
    "paper": Budget(name="paper", rollouts=2000, vae_epochs=200, mdrnn_epochs=60,
                    generations=10_000, popsize=24, checkpoint_every=100),
    "quick": Budget(name="quick", rollouts=100, vae_epochs=4, vae_batch=16, mdrnn_epochs=5,
                    lr_patience=2, stop_patience=4, generations=40, popsize=8,
                    checkpoint_every=10),
    # The most this 2-core machine affords per run for a 30-trial, 2-seed study (about 5
    # minutes a run on one core): quick's world model, 1.5x its controller generations,
    # CMA-ES started from the reward model's controller (from zero, 60 x 8 generations
    # reached a normalised 0.2-0.4; docs/signal.md). Dream training was measured not to
    # transfer, so it trains in the scene. Its viewpoint signal is benchmarks/bench_signal.py's.
    "standard": Budget(name="standard", rollouts=100, vae_epochs=4, vae_batch=16,
                       mdrnn_epochs=5, lr_patience=2, stop_patience=4, generations=60,
                       popsize=8, checkpoint_every=10, controller_init="reward_model"),
    # Built for decisions (issue 31): standard's rollouts, MDN-RNN and controller, and a
    # VAE trained twice as long (8 epochs at standard's batch 16 and lr) on the fast
    # kernels (1.73x the images/s at batch 16, the same numbers to rounding), retrained
    # from the next derived seed, up to 6 trainings, when it collapses or its latents miss
    # the target (held-out probe below 0.6, and below 0.6 of what the same frames' pixels
    # read, so a view that hides the target is not retrained; the committed standard
    # runs' gap). On the AMD
    # EPYC at 8 views x 3 world models, G = 0: within-view variance 0.62 against
    # standard's 3.92 at 1.27x the CPU seconds, retries included: price 0.20 [0.07, 0.34]
    # (benchmarks/bench_world_noise.py, candidate decision-probe6; docs/fidelity.md).
    # Without the rule one world model in 24 was image-blind (price 1.5); with 3 attempts
    # it still was. Earlier definitions: docs/changelog.md.
    "decision": Budget(name="decision", rollouts=100, vae_epochs=8, vae_batch=16,
                       mdrnn_epochs=5, lr_patience=2, stop_patience=4, generations=60,
                       popsize=8, checkpoint_every=10, controller_init="reward_model",
                       vae_kernels="fast", probe_min_accuracy=0.6, probe_reference="pixels",
                       vae_attempts=6),
    "smoke": Budget(name="smoke", rollouts=8, vae_epochs=1, mdrnn_epochs=1, vae_batch=32,
                    mdrnn_batch=4, generations=6, popsize=4, eval_every=2,
                    checkpoint_every=2, check_collapse=False),
}

# decision with the VAE miss rule of issue 41: a VAE that does not learn what its
# view shows is recorded and kept, not retrained until a seed passes (only a collapse,
# a fault, is retrained). At views that are hard to perceive from, decision spent up
# to 3x the seconds and then kept whichever VAE happened to pass; here the view's
# difficulty is the measurement. For the perception scenes (scenes/perception-*.toml).
PRESETS["perception"] = dataclasses.replace(PRESETS["decision"], name="perception",
                                           vae_miss_rule="record")


def get_budget(name: str, **overrides: Any) -> Budget:
    """A preset by name, with field overrides; changed presets are renamed ``<name>+custom``."""
    if name not in PRESETS:
        raise ValueError(f"unknown budget {name!r}; allowed: {', '.join(PRESETS)}")
    base = PRESETS[name]
    overrides = {k: v for k, v in overrides.items() if k != "name"}
    if not overrides:
        return base
    changed = replace_checked(base, overrides)
    if changed != base:
        changed = dataclasses.replace(changed, name=f"{name}+custom")
    return changed


def budget_from_table(values: dict[str, Any], default_preset: str) -> Budget:
    """A study or grid file's ``[budget]`` table: ``preset`` plus field overrides.

    Errors are prefixed with ``[budget]`` so they point at the table in the file.
    """
    values = dict(values)
    preset = values.pop("preset", default_preset)
    try:
        if not isinstance(preset, str):
            raise ValueError(f"preset must be a string, got {preset!r}")
        return get_budget(preset, **values)
    except ValueError as exc:
        raise ValueError(f"[budget] {exc}") from None


def budget_from_dict(data: dict[str, Any]) -> Budget:
    """Inverse of ``Budget.to_dict`` (for cached results)."""
    return Budget(**data)
