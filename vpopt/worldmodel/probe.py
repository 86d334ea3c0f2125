"""Linear probes of the VAE latent: does it still encode the target and the arm's tip?

A VAE under a strong KL term drops small objects first; a 12 cm target seen from far
away is a few pixels. Two probes on the latent means, fitted on training rollouts and
scored on held-out rollouts (split by rollout, so no frame of a scored rollout is seen):

- target corner: ``StandardScaler + LogisticRegression`` on ``mu``; accuracy vs chance
  ``1 / n_classes`` (0.25 for the four corners);
- tip position: ``StandardScaler + Ridge`` from ``mu`` to the tip's xyz; held-out R^2
  (``sklearn.metrics.r2_score``, mean over x, y, z; 1 = perfect, 0 = no better than the
  held-out mean, negative = worse);
- target position (a scene with target regions, where the target is anywhere in a region
  and "which corner" is no longer the question): the same ridge from ``mu`` to the
  target's centre, held-out ``target_r2`` (variance-weighted over x, y, z, so an axis a
  flat region does not vary along counts for nothing) and ``target_rmse`` (metres).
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


def probe_target(latents_train: Any, targets_train: Any, latents_heldout: Any,
                 targets_heldout: Any, *, ridge_alpha: float = 1.0) -> dict[str, float]:
    """Where is the target? ``StandardScaler + Ridge`` from per-frame features ``(N, L)``
    (or per rollout ``(R, T, L)`` with centres ``(R, 3)``, or any per-frame points
    ``(R, T, 3)`` such as the tip's) to the target's centre, fitted
    on the training frames and scored on the held-out ones (module doc). Returns
    ``{"target_r2", "target_rmse", "target_sd"}``: ``target_sd`` is the held-out centres'
    RMS spread about their mean, the RMSE of knowing nothing."""
    def frames(z: Any, c: Any) -> tuple[np.ndarray, np.ndarray]:
        z, c = np.asarray(z, np.float64), np.asarray(c, np.float64)
        if z.ndim == 3:  # per rollout: centres (R, 3) repeated, or per frame (R, T, 3)
            c = c if c.ndim == 3 else np.repeat(c[:, None, :], z.shape[1], axis=1)
            z, c = z.reshape(-1, z.shape[-1]), c.reshape(-1, 3)
        if z.ndim != 2 or c.shape != (len(z), 3) or not len(z):
            raise ValueError(f"features {np.shape(z)} and centres {np.shape(c)} do not "
                             "describe the same (non-empty) frames")
        return z, c
    z_tr, y_tr = frames(latents_train, targets_train)
    z_ho, y_ho = frames(latents_heldout, targets_heldout)
    reg = make_pipeline(StandardScaler(), Ridge(alpha=ridge_alpha)).fit(z_tr, y_tr)
    y_hat = reg.predict(z_ho)
    return {"target_r2": float(r2_score(y_ho, y_hat, multioutput="variance_weighted")),
            "target_rmse": float(np.sqrt(np.mean(np.sum((y_hat - y_ho) ** 2, axis=1)))),
            "target_sd": float(np.sqrt(np.mean(np.sum((y_ho - y_ho.mean(0)) ** 2, axis=1))))}


def pixel_features(frames_train: Any, frames_heldout: Any, components: int = 64
                   ) -> tuple[np.ndarray, np.ndarray, int]:
    """``PCA(components, whiten=True)`` of flattened frames in ``[0, 1]``, fitted on the
    training frames (``random_state`` 0, one BLAS thread): ``(train, held-out, n)``;
    frames ``(R, T, 3, S, S)`` or ``(N, 3, S, S)``, uint8."""
    from sklearn.decomposition import PCA
    from threadpoolctl import threadpool_limits

    def flat(frames: Any) -> np.ndarray:
        x = np.asarray(frames)
        x = x.reshape(-1, *x.shape[2:]) if x.ndim == 5 else x
        if x.ndim != 4 or not len(x):
            raise ValueError(f"frames {np.shape(frames)} are not (non-empty) images")
        return x.reshape(len(x), -1).astype(np.float32) / np.float32(255.0)
    x_tr, x_ho = flat(frames_train), flat(frames_heldout)
    n_comp = min(components, len(x_tr) - 1, x_tr.shape[1])
    with threadpool_limits(limits=1):
        pca = PCA(n_comp, whiten=True, svd_solver="randomized", random_state=0)
        return pca.fit_transform(x_tr), pca.transform(x_ho), int(n_comp)


def probe_pixels_target(frames_train: Any, targets_train: Any, frames_heldout: Any,
                        targets_heldout: Any, *, components: int = 64) -> dict[str, float]:
    """What the frames show of *where* the target is: :func:`probe_target` on the
    :func:`pixel_features` of the frames (per rollout ``(R, T, 3, S, S)`` with centres
    ``(R, 3)``). The reference a region scene's latent ``target_r2`` is judged against."""
    from threadpoolctl import threadpool_limits

    f_tr, f_ho, n = pixel_features(frames_train, frames_heldout, components)
    t_tr, t_ho = np.asarray(targets_train), np.asarray(targets_heldout)
    if np.ndim(frames_train) == 5:
        t_tr = np.repeat(t_tr, np.shape(frames_train)[1], axis=0)
        t_ho = np.repeat(t_ho, np.shape(frames_heldout)[1], axis=0)
    with threadpool_limits(limits=1):
        return {**probe_target(f_tr, t_tr, f_ho, t_ho), "components": n}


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
    from threadpoolctl import threadpool_limits

    def labels(frames: Any, corners: Any) -> np.ndarray:
        c = np.asarray(corners).reshape(-1)
        if np.ndim(frames) == 5 and len(c) == np.shape(frames)[0]:
            c = np.repeat(c, np.shape(frames)[1])
        n = int(np.prod(np.shape(frames)[:2 if np.ndim(frames) == 5 else 1]))
        if len(c) != n or n == 0:
            raise ValueError(f"frames {np.shape(frames)} and corners {np.shape(corners)} do "
                             "not describe the same (non-empty) frames")
        return c
    c_tr, c_ho = labels(frames_train, corners_train), labels(frames_heldout, corners_heldout)
    k = _check_classes(c_tr.astype(np.int64), c_ho.astype(np.int64), None)
    z_tr, z_ho, n_comp = pixel_features(frames_train, frames_heldout, components)
    with threadpool_limits(limits=1):
        clf = make_pipeline(StandardScaler(), LogisticRegression(max_iter=max_iter))
        clf.fit(z_tr, c_tr)
        accuracy = float(np.mean(clf.predict(z_ho) == c_ho))
    return {"corner_accuracy": accuracy, "chance": 1.0 / k, "components": int(n_comp),
            "n_train": int(len(z_tr)), "n_heldout": int(len(z_ho))}
