"""Linear probes of the VAE latent: does it still encode the target and the arm's tip?

A VAE under a strong KL term drops small objects first; a 12 cm target seen from far
away is a few pixels. Two probes on the latent means, fitted on training rollouts and
scored on held-out rollouts (split by rollout, so no frame of a scored rollout is seen):

- target corner: ``StandardScaler + LogisticRegression`` on ``mu``; accuracy vs chance
  ``1 / n_classes`` (0.25 for the four corners);
- tip position: ``StandardScaler + Ridge`` from ``mu`` to the tip's xyz; held-out R^2
  (``sklearn.metrics.r2_score``, mean over x, y, z; 1 = perfect, 0 = no better than the
  held-out mean, negative = worse).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.linear_model import LogisticRegression, Ridge
from sklearn.metrics import r2_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler


def _frames_view(name: str, latents: Any, corners: Any, tips: Any
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame arrays: ``(N, L)``, ``(N,)``, ``(N, 3)``; rollout-shaped input
    ``(R, T, L)``, corners ``(R,)``, tips ``(R, T, 3)`` is flattened, corners repeated."""
    z = np.asarray(latents, dtype=np.float64)
    c = np.asarray(corners)
    t = np.asarray(tips, dtype=np.float64)
    if z.ndim == 3:
        n_roll, n_steps = z.shape[:2]
        if c.shape == (n_roll,):
            c = np.repeat(c, n_steps)
        z, t = z.reshape(n_roll * n_steps, -1), t.reshape(n_roll * n_steps, -1)
    c = c.reshape(-1)
    if z.ndim != 2 or t.ndim != 2 or not len(z) == len(c) == len(t):
        raise ValueError(f"{name}: latents {np.shape(latents)}, corners {np.shape(corners)} and "
                         f"tips {np.shape(tips)} do not describe the same frames")
    if len(z) == 0:
        raise ValueError(f"{name}: no frames")
    if not np.issubdtype(c.dtype, np.integer):
        raise ValueError(f"{name}: corners must be integer class ids, got dtype {c.dtype}")
    return z, c.astype(np.int64), t


def _check_classes(c_train: np.ndarray, c_held: np.ndarray, n_classes: int | None) -> int:
    classes = set(range(n_classes)) if n_classes is not None else set(c_train) | set(c_held)
    present = set(c_train.tolist())
    outside = (present | set(c_held.tolist())) - classes
    if outside:
        raise ValueError(f"corner ids {sorted(outside)} are outside 0..{n_classes - 1}")
    missing = sorted(classes - present)
    if missing:
        raise ValueError(
            f"probe training rollouts have no frame of corner class(es) {missing} "
            f"(present: {sorted(present)}); the probe cannot be fitted - collect more "
            "rollouts or split train/held-out stratified by corner")
    if len(classes) < 2:
        raise ValueError(f"probe needs at least two corner classes, got {sorted(classes)}")
    return len(classes)


def probe_latents(
    latents_train: Any, corners_train: Any, tips_train: Any,
    latents_heldout: Any, corners_heldout: Any, tips_heldout: Any,
    *, n_classes: int | None = 4, ridge_alpha: float = 1.0, max_iter: int = 2000,
) -> dict[str, float]:
    """Fit both probes on the training frames and score them on the held-out ones.

    Inputs per frame (``(N, L)``, ``(N,)``, ``(N, 3)``) or per rollout (``(R, T, L)``,
    ``(R,)``, ``(R, T, 3)``). ``n_classes`` is the number of corner ids (``0..n-1``, all
    needed in training); ``None`` takes the ids that occur. Raises ``ValueError`` when a
    class is missing from the training frames or the shapes disagree. Returns
    ``{"corner_accuracy", "chance", "tip_r2", "n_train", "n_heldout"}``.
    """
    z_tr, c_tr, t_tr = _frames_view("train", latents_train, corners_train, tips_train)
    z_ho, c_ho, t_ho = _frames_view("heldout", latents_heldout, corners_heldout, tips_heldout)
    if z_tr.shape[1] != z_ho.shape[1] or t_tr.shape[1] != t_ho.shape[1]:
        raise ValueError(f"train/held-out widths differ: latents {z_tr.shape[1]} vs "
                         f"{z_ho.shape[1]}, tips {t_tr.shape[1]} vs {t_ho.shape[1]}")
    k = _check_classes(c_tr, c_ho, n_classes)
    clf = make_pipeline(StandardScaler(), LogisticRegression(max_iter=max_iter))
    clf.fit(z_tr, c_tr)
    reg = make_pipeline(StandardScaler(), Ridge(alpha=ridge_alpha))
    reg.fit(z_tr, t_tr)
    return {
        "corner_accuracy": float(np.mean(clf.predict(z_ho) == c_ho)),
        "chance": 1.0 / k,
        "tip_r2": float(r2_score(t_ho, reg.predict(z_ho))),
        "n_train": int(len(z_tr)),
        "n_heldout": int(len(z_ho)),
    }


def probe_pixels(
    frames_train: Any, corners_train: Any, frames_heldout: Any, corners_heldout: Any,
    *, components: int = 64, max_iter: int = 2000,
) -> dict[str, float]:
    """What the frames *show*: the corner probe of :func:`probe_latents` on pixels.

    ``frames`` uint8 ``(R, T, 3, S, S)`` with ``corners`` ``(R,)``, or per frame
    ``(N, 3, S, S)`` with ``(N,)``. ``PCA(components, whiten=True)`` is fitted on the
    training frames (unsupervised; ``random_state`` 0), then the same
    ``StandardScaler + LogisticRegression`` as the latent probe, scored on the held-out
    frames. A view whose obstacle hides the target reads it near chance here too, so a
    VAE's accuracy can be judged against what its camera could give it
    (``vpopt.objective.vae_attempts``, ``budget.probe_reference = "pixels"``). BLAS runs
    on one thread: the accuracy does not depend on how many processes share the machine.
    Returns ``{"corner_accuracy", "chance", "components", "n_train", "n_heldout"}``.
    """
    from sklearn.decomposition import PCA
    from threadpoolctl import threadpool_limits

    def flat(frames: Any, corners: Any) -> tuple[np.ndarray, np.ndarray]:
        x, c = np.asarray(frames), np.asarray(corners).reshape(-1)
        if x.ndim == 5:
            c = np.repeat(c, x.shape[1]) if len(c) == x.shape[0] else c
            x = x.reshape(-1, *x.shape[2:])
        if x.ndim != 4 or len(x) != len(c) or len(x) == 0:
            raise ValueError(f"frames {np.shape(frames)} and corners {np.shape(corners)} do "
                             "not describe the same (non-empty) frames")
        return x.reshape(len(x), -1).astype(np.float32) / np.float32(255.0), c
    x_tr, c_tr = flat(frames_train, corners_train)
    x_ho, c_ho = flat(frames_heldout, corners_heldout)
    k = _check_classes(c_tr.astype(np.int64), c_ho.astype(np.int64), None)
    n_comp = min(components, len(x_tr) - 1, x_tr.shape[1])
    with threadpool_limits(limits=1):
        pca = PCA(n_comp, whiten=True, svd_solver="randomized", random_state=0)
        clf = make_pipeline(StandardScaler(), LogisticRegression(max_iter=max_iter))
        clf.fit(pca.fit_transform(x_tr), c_tr)
        accuracy = float(np.mean(clf.predict(pca.transform(x_ho)) == c_ho))
    return {"corner_accuracy": accuracy, "chance": 1.0 / k, "components": int(n_comp),
            "n_train": int(len(x_tr)), "n_heldout": int(len(x_ho))}
