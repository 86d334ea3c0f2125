"""World-model networks (VAE, MDN-RNN, linear controller), their training and probes.

Modules: ``vae``, ``mdrnn``, ``controller`` (networks); ``fitting`` (the paper's Adam /
plateau-halving / early-stopping schedule); ``train_vae`` (with collapse detection),
``train_mdrnn``; ``probe`` (linear probes of the latent); ``checkpoint`` (checksummed,
atomic save/load). All training functions are pure over numpy arrays plus a ``Budget``.
"""

from __future__ import annotations

from vpopt.worldmodel.checkpoint import CorruptCheckpointError, load_checkpoint, save_checkpoint
from vpopt.worldmodel.controller import Controller, population_actions
from vpopt.worldmodel.mdrnn import MDRNN, MDNOutput, MDRNNCell, gmm_nll, mdrnn_loss
from vpopt.worldmodel.probe import probe_latents
from vpopt.worldmodel.train_mdrnn import SequenceSet, terminal_flags, train_mdrnn
from vpopt.worldmodel.train_vae import (
    VAECollapseError,
    check_vae_collapse,
    train_vae,
    vae_collapse_stats,
)
from vpopt.worldmodel.vae import VAE, encode_mean, to_float_images, vae_loss

__all__ = [
    "MDRNN", "VAE", "Controller", "CorruptCheckpointError", "MDNOutput", "MDRNNCell",
    "SequenceSet", "VAECollapseError", "check_vae_collapse", "encode_mean", "gmm_nll",
    "load_checkpoint", "mdrnn_loss", "population_actions", "probe_latents", "save_checkpoint",
    "terminal_flags", "to_float_images", "train_mdrnn", "train_vae", "vae_collapse_stats",
    "vae_loss",
]
