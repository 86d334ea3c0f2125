"""Where a world model's seed noise comes from: its rollouts, its VAE or its MDN-RNN.

A world model's seed sets three things, each from its own stream
(``pipeline.streams``): the rollouts collected (``data``, with their train/held-out
``split``), the VAE's initialisation, minibatch order and sampling noise (``vae``), and
the MDN-RNN's initialisation and window order (``mdrnn``). ``pipeline.variant_streams``
redraws one part while keeping the others, so one view's world models can share their
rollouts (or their rollouts and VAE) and differ in the rest.

**The design** (a staggered nested design, Bainbridge 1965: every level replicated once
a view, so each component gets as many degrees of freedom as there are views at five
world models a view instead of eight). ``NODES`` are the five world models of a view,
as ``(seed index, variant)``; the layout every function here takes is ``y (V, 5)``, one
row a view, the columns in ``NODES``' order::

    0  seed s0, every part from s0                (the plain world model of s0)
    1  s0's rollouts and VAE, another MDN-RNN     (variant mdrnn = 1)
    2  s0's rollouts, another VAE and its MDN-RNN (variant vae = 1)
    3  seed s1, plain
    4  seed s2, plain

Model: ``y = mu_v + D + U + M``, the rollouts' effect ``D``, the VAE's within its
rollouts ``U`` and the MDN-RNN's within its VAE ``M``, independent, variances ``s2_d``,
``s2_u``, ``s2_m``. Method-of-moments estimates, each contrast's expectation written
beside it::

    c_m = y1 - y0                 E c_m^2 = 2 s2_m
    c_u = y2 - (y0 + y1) / 2      E c_u^2 = 2 s2_u + 1.5 s2_m
    s2_W: the variance of y0, y3, y4 within a view, pooled over views
                                  E s2_W  = s2_d + s2_u + s2_m

so ``s2_m = mean(c_m^2) / 2``, ``s2_u = (mean(c_u^2) - 1.5 s2_m) / 2``, ``s2_d = s2_W -
s2_u - s2_m``; each part's share of the within-view variance is its estimate (clipped
at 0) over their sum. The design before its last column (``y (V, 4)``: no s2 yet) is
estimated the same way, ``s2_W`` then from s0 and s1 alone (one degree of freedom a
view instead of two). Intervals (``split_intervals``): a parametric bootstrap from an
explicit ``numpy.random.Generator``; their coverage on simulated designs is tested.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: a view's five world models: (index into the seed list, variant of pipeline.variant_streams)
NODES: tuple[tuple[int, dict[str, int]], ...] = (
    (0, {}), (0, {"mdrnn": 1}), (0, {"vae": 1}), (1, {}), (2, {}))
#: the component names, in the order of ``split_components``' keys
PARTS = ("data", "vae", "mdrnn")


def node_label(node: tuple[int, dict[str, int]]) -> str:
    """``s0``, ``s0-mdrnn1``, ``s0-vae1``: a node's name in file names and tables."""
    index, variant = node
    return f"s{index}" + "".join(f"-{k}{v}" for k, v in sorted(variant.items()) if v)


def _checked(y: Any) -> np.ndarray:
    y = np.asarray(y, dtype=float)
    if y.ndim != 2 or y.shape[1] not in (len(NODES) - 1, len(NODES)) or y.shape[0] < 2 \
            or not np.isfinite(y).all():
        raise ValueError(f"need a finite (views, {len(NODES)}) array (or (views, "
                         f"{len(NODES) - 1}) before s2) with >= 2 views (columns in NODES' "
                         f"order), got shape {y.shape}")
    return y


def _components(y: np.ndarray) -> dict[str, np.ndarray]:
    """The estimates of designs ``(..., V, 5)``, vectorised over the leading axes."""
    var_m = np.mean((y[..., 1] - y[..., 0]) ** 2, axis=-1) / 2
    var_u = (np.mean((y[..., 2] - (y[..., 0] + y[..., 1]) / 2) ** 2, axis=-1) - 1.5 * var_m) / 2
    plain = [0, 3, 4][:y.shape[-1] - 2]  # s0, s1 (and s2 once it is there)
    var_w = np.mean(np.var(y[..., plain], axis=-1, ddof=1), axis=-1)
    comp = {"data": var_w - var_u - var_m, "vae": var_u, "mdrnn": var_m}
    total = sum(np.maximum(v, 0.0) for v in comp.values())
    out = {f"var_{k}": v for k, v in comp.items()}
    out["var_within"] = var_w
    with np.errstate(invalid="ignore", divide="ignore"):
        out.update({f"share_{k}": np.where(total > 0, np.maximum(v, 0.0) / total, np.nan)
                    for k, v in comp.items()})
    return out


def split_components(y: Any) -> dict[str, float]:
    """``{"var_data", "var_vae", "var_mdrnn", "var_within", "share_data", ...}`` of a
    ``(V, 5)`` design, or ``(V, 4)`` before s2 (module doc); ``var_within`` is the pooled
    within-view variance of the plain world models (columns 0, 3 and 4)."""
    return {k: float(v) for k, v in _components(_checked(y)).items()}


def split_intervals(y: Any, rng: np.random.Generator, n_boot: int = 4000,
                    level: float = 0.95) -> dict[str, list[float]]:
    """Percentile intervals of each share (``share_<part>``) and component (``var_<part>``,
    ``var_within``) by a parametric bootstrap: ``n_boot`` designs of the same size drawn
    from the module's normal model at the estimated components (clipped at 0), each
    estimated again. Measured coverage of the nominal 95% at 8 views: 0.88 to 0.98 over
    three splits (150 designs each; the views-resampled bootstrap gave 0.80); it assumes
    one noise level at every view."""
    y = _checked(y)
    comp = split_components(y)
    var = [max(comp[f"var_{p}"], 0.0) for p in PARTS]
    draws = _components(simulate(rng, y.shape[0], *var, view_sd=0.0, n=n_boot)
                        [..., :y.shape[1]])
    lo, hi = 100 * (1 - level) / 2, 100 * (1 + level) / 2
    return {k: [float(np.nanpercentile(v, lo)), float(np.nanpercentile(v, hi))]
            for k, v in draws.items()}


def simulate(rng: np.random.Generator, views: int, var_data: float, var_vae: float,
             var_mdrnn: float, view_sd: float = 2.0, n: int | None = None) -> np.ndarray:
    """A ``(views, 5)`` design drawn from the module's model, or ``n`` of them
    ``(n, views, 5)`` (the bootstrap's and the calibration tests')."""
    lead = (views,) if n is None else (n, views)
    mu = rng.normal(0, view_sd, (*lead, 1))
    d = rng.normal(0, np.sqrt(var_data), (*lead, 3))
    u = rng.normal(0, np.sqrt(var_vae), (*lead, 4))
    m = rng.normal(0, np.sqrt(var_mdrnn), (*lead, 5))
    # columns: s0 (d0 u0 m0), s0-mdrnn1 (d0 u0 m1), s0-vae1 (d0 u1 m2), s1 (d1 u2 m3), s2
    y = np.stack([d[..., 0] + u[..., 0] + m[..., 0], d[..., 0] + u[..., 0] + m[..., 1],
                  d[..., 0] + u[..., 1] + m[..., 2], d[..., 1] + u[..., 2] + m[..., 3],
                  d[..., 2] + u[..., 3] + m[..., 4]], axis=-1)
    return mu + y


#: (label, scene, pan, tilt): the nested design's six views (the paper's a, c, f, a steep
#: view, one behind the arm, the occluded scene's hidden region), the paper's b and e
DESIGN_VIEWS: tuple[tuple[str, str, float, float], ...] = (
    ("a", "paper", 0, 30), ("c", "paper", 90, 30), ("f", "paper", 90, 45),
    ("steep", "paper", 0, 80), ("behind", "paper", 180, 15), ("hidden", "occluded", 270, 15),
    ("b", "paper", 45, 30), ("e", "paper", 45, 45))
