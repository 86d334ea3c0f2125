"""The search space: the allowed zone of the viewpoint sphere and its geometry.

A trial proposes ``theta`` (pan) and ``phi`` (tilt) in degrees, and ``radius`` in metres
when the study searches it. ``theta`` lives in the study's pan range ``[low, high]`` (for
example ``[-180, 180]`` or ``[0, 360]``) and is reduced to ``[0, 360)`` only when it
becomes a :class:`~vpopt.scene.viewpoint.Viewpoint`. A pan range that spans 360 degrees
is periodic: its two ends are the same camera.

Points are ``(n, 3)`` float arrays of ``[theta, phi, radius]`` in trial coordinates. The
Gaussian process never sees angles: :meth:`Zone.features` maps a point to its viewing
direction's unit vector (plus the radius scaled to ``[0, 1]`` when it is searched), so
``theta = 359`` and ``theta = 1`` are neighbours and neighbourhoods are spherical caps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from vpopt.config import doc
from vpopt.scene.viewpoint import DEFAULT_RADIUS, PAPER_GRID, Viewpoint

#: Names of the trial parameters (the Optuna distributions) of a viewpoint.
PAN, TILT, RADIUS = "theta", "phi", "radius"


@dataclass(frozen=True)
class Zone:
    """Pan/tilt ranges (degrees) and a radius interval (``low == high`` when fixed)."""

    pan: tuple[float, float]
    tilt: tuple[float, float]
    radius: tuple[float, float]

    @property
    def periodic(self) -> bool:
        return self.pan[1] - self.pan[0] >= 360.0 - 1e-9

    @property
    def radius_searched(self) -> bool:
        return self.radius[1] > self.radius[0]

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Map points of the unit cube (``(n, 2)`` or ``(n, 3)``) onto the zone, area-uniformly.

        Uniform in pan and in ``sin(phi)`` is uniform in area on the sphere, so QMC points of
        the cube become evenly spread viewing directions (no crowding near the pole).
        """
        u = np.atleast_2d(np.asarray(u, dtype=float))
        lo, hi = np.sin(np.radians(self.tilt))
        theta = self.pan[0] + u[:, 0] * (self.pan[1] - self.pan[0])
        phi = np.degrees(np.arcsin(np.clip(lo + u[:, 1] * (hi - lo), -1.0, 1.0)))
        w = u[:, 2] if u.shape[1] > 2 else np.full(len(u), 0.5)
        radius = self.radius[0] + w * (self.radius[1] - self.radius[0])
        return self.clip(np.column_stack([theta, phi, radius]))

    def qmc(self, n: int, seed: int) -> np.ndarray:
        """``n`` scrambled-Sobol points spread evenly over the zone (``n`` a power of 2 is best)."""
        m = max(0, math.ceil(math.log2(max(n, 1))))
        return self.from_unit(_sobol(seed).random_base2(m)[:n])

    def qmc_point(self, index: int, seed: int) -> np.ndarray:
        """Point ``index`` of the zone's Sobol sequence for ``seed`` (shape ``(3,)``)."""
        return self.qmc(index + 1, seed)[index]

    def clip(self, points: np.ndarray) -> np.ndarray:
        """Wrap pan into range if periodic (else clip), clip tilt and radius."""
        p = np.array(points, dtype=float, copy=True).reshape(-1, 3)
        lo, hi = self.pan
        p[:, 0] = lo + np.mod(p[:, 0] - lo, 360.0) if self.periodic else np.clip(p[:, 0], lo, hi)
        p[:, 1] = np.clip(p[:, 1], *self.tilt)
        p[:, 2] = np.clip(p[:, 2], *self.radius)
        return p

    def features(self, points: np.ndarray) -> np.ndarray:
        """GP inputs: the unit viewing direction, plus the radius scaled to [0, 1] if searched."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        t, f = np.radians(p[:, 0]), np.radians(p[:, 1])
        cols = [np.cos(f) * np.cos(t), np.cos(f) * np.sin(t), np.sin(f)]
        if self.radius_searched:
            cols.append((p[:, 2] - self.radius[0]) / (self.radius[1] - self.radius[0]))
        return np.column_stack(cols)

    def perturb(self, centers: np.ndarray, sigma_deg: float, n_each: int,
                rng: np.random.Generator) -> np.ndarray:
        """``n_each`` Gaussian perturbations (``sigma_deg`` of arc) around each centre."""
        c = np.repeat(np.asarray(centers, dtype=float).reshape(-1, 3), n_each, axis=0)
        step = rng.normal(0.0, sigma_deg, size=(len(c), 2))
        # A step of d degrees of arc along the pan circle is d / cos(phi) degrees of pan.
        cos_phi = np.maximum(np.cos(np.radians(c[:, 1])), 0.05)
        c[:, 0] += step[:, 0] / cos_phi
        c[:, 1] += step[:, 1]
        if self.radius_searched:
            span = self.radius[1] - self.radius[0]
            c[:, 2] += rng.normal(0.0, span * sigma_deg / 90.0, size=len(c))
        return self.clip(c)

    def contains(self, theta: float, phi: float, radius: float) -> bool:
        return (self.pan[0] <= theta <= self.pan[1] and self.tilt[0] <= phi <= self.tilt[1]
                and self.radius[0] <= radius <= self.radius[1])

    def to_pan(self, theta: float) -> float | None:
        """``theta`` (any representation) in the pan range's coordinates, or None if outside."""
        for k in (0, -1, 1, -2, 2):
            t = float(theta) % 360.0 + 360.0 * k
            if self.pan[0] - 1e-9 <= t <= self.pan[1] + 1e-9:
                return min(max(t, self.pan[0]), self.pan[1])
        return None


def _sobol(seed: int) -> Any:
    from scipy.stats import qmc  # lazily: scipy.stats costs a second to import

    try:  # scipy >= 1.15 names the generator ``rng``; older releases call it ``seed``.
        return qmc.Sobol(d=3, scramble=True, rng=np.random.default_rng(seed))
    except TypeError:  # pragma: no cover - old scipy
        return qmc.Sobol(d=3, scramble=True, seed=np.random.default_rng(seed))


def angular_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Great-circle angle in degrees between rows of ``a`` and ``b`` (``[theta, phi, ...]``)."""
    def unit(p: np.ndarray) -> np.ndarray:
        p = np.atleast_2d(np.asarray(p, dtype=float))
        t, f = np.radians(p[:, 0]), np.radians(p[:, 1])
        return np.column_stack([np.cos(f) * np.cos(t), np.cos(f) * np.sin(t), np.sin(f)])
    return np.degrees(np.arccos(np.clip(np.sum(unit(a) * unit(b), axis=1), -1.0, 1.0)))


def candidate_points(zone: Zone, evaluated: np.ndarray, order: np.ndarray, seed: int,
                     n: int = 4096) -> np.ndarray:
    """Dense QMC points, the evaluated points and local perturbations of the best few."""
    rng = np.random.default_rng([seed, 7])
    top = evaluated[order[:3]]
    local = [zone.perturb(top, s, 64, rng) for s in (1.5, 4.0, 10.0)]
    return np.vstack([zone.qmc(n, seed), evaluated, *local])


def spread(points: np.ndarray, order: Any, n: int, separation_deg: float,
           taken: np.ndarray | None = None) -> list[int]:
    """The first ``n`` indices of ``order`` whose points are ``separation_deg`` of arc from
    every point of ``taken`` and from each other (fewer if no more are that far apart)."""
    kept = [] if taken is None else list(np.asarray(taken, dtype=float).reshape(-1, 3))
    out: list[int] = []
    for i in order:
        if len(out) == n:
            break
        if all(angular_distance(points[i], q)[0] >= separation_deg for q in kept):
            out.append(int(i))
            kept.append(points[i])
    return out


def nearest(p: np.ndarray, points: np.ndarray) -> tuple[int, float]:
    """The index of the row of ``points`` nearest ``p``, and its angle in degrees (a
    point at another radius is another camera: it counts as 1000 degrees per metre)."""
    d = angular_distance(np.repeat(p[None, :], len(points), axis=0), points)
    d = d + 1e3 * np.abs(points[:, 2] - p[2])
    k = int(np.argmin(d))
    return k, float(d[k])


def _pair(name: str, value: Any) -> tuple[float, float]:
    ok = isinstance(value, tuple | list) and len(value) == 2 and all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
        for v in value)
    if not ok:
        raise ValueError(f"search.{name} must be [low, high] (two numbers), got {value!r}")
    return float(value[0]), float(value[1])


@dataclass(frozen=True)
class SearchSpace:
    """Where on the sphere a study may put the camera (the study file's ``[search]`` table)."""

    pan: tuple[float, float] = doc(
        "pan (theta) range [low, high] in degrees, -360 <= low < high <= low + 360; a range "
        "spanning 360 degrees is periodic (pan wraps around)", default=(0.0, 360.0))
    tilt: tuple[float, float] = doc(
        "tilt (phi) range [low, high] in degrees above the table, 0 < low < high <= 90",
        default=(10.0, 85.0))
    radius: Any = doc(
        "camera distance in metres: a number (fixed) or [low, high] (searched)",
        default=DEFAULT_RADIUS)

    def __post_init__(self) -> None:
        pan, tilt = _pair("pan", self.pan), _pair("tilt", self.tilt)
        if not (-360.0 <= pan[0] < pan[1] <= pan[0] + 360.0 and pan[0] < 360.0):
            raise ValueError(
                f"search.pan must satisfy -360 <= low < high <= low + 360, got {list(self.pan)}")
        if not 0.0 < tilt[0] < tilt[1] <= 90.0:
            raise ValueError(
                f"search.tilt must satisfy 0 < low < high <= 90 degrees, got {list(self.tilt)}")
        radius = self.radius
        if isinstance(radius, int | float) and not isinstance(radius, bool):
            radius = (float(radius), float(radius))
        else:
            radius = _pair("radius", radius)
        if not 0.0 < radius[0] <= radius[1]:
            raise ValueError(f"search.radius must be > 0 metres, got {self.radius!r}")
        object.__setattr__(self, "pan", pan)
        object.__setattr__(self, "tilt", tilt)
        object.__setattr__(self, "radius", radius[0] if radius[0] == radius[1] else radius)

    def zone(self) -> Zone:
        r = self.radius
        return Zone(self.pan, self.tilt, r if isinstance(r, tuple) else (r, r))

    def to_dict(self) -> dict[str, Any]:
        r = self.radius
        return {"pan": list(self.pan), "tilt": list(self.tilt),
                "radius": list(r) if isinstance(r, tuple) else r}

    def default_radius(self) -> float:
        """The radius of warm-start/paper points: the paper's if allowed, else the midpoint."""
        lo, hi = self.zone().radius
        return DEFAULT_RADIUS if lo <= DEFAULT_RADIUS <= hi else (lo + hi) / 2.0

    def params(self, viewpoint: Viewpoint) -> dict[str, float] | None:
        """Trial parameters of ``viewpoint``, or None if it is outside the space."""
        zone, theta = self.zone(), self.zone().to_pan(viewpoint.theta)
        if theta is None or not zone.contains(theta, viewpoint.phi, viewpoint.radius):
            return None
        out = {PAN: theta, TILT: viewpoint.phi}
        if zone.radius_searched:
            out[RADIUS] = viewpoint.radius
        return out

    def viewpoint(self, params: dict[str, float]) -> Viewpoint:
        """The camera of a trial's parameters (radius from the params when searched)."""
        r = params.get(RADIUS, self.zone().radius[0])
        return Viewpoint(float(params[PAN]), float(params[TILT]), float(r))

    def paper_points(self) -> list[tuple[str, Viewpoint]]:
        """The paper's six viewpoints (Table I) at :meth:`default_radius`, labelled a..f."""
        r = self.default_radius()
        return [(label, Viewpoint(t, p, r)) for label, t, p in PAPER_GRID]


def suggest_viewpoint(trial: Any, config: Any) -> Viewpoint:
    """Ask the sampler for ``theta``/``phi`` (and ``radius`` if searched) in
    ``config.search``'s zone: ``trial`` an ``optuna.Trial``, ``config`` a ``StudyConfig``
    (its ``search`` is a :class:`SearchSpace`)."""
    zone = config.search.zone()
    params = {PAN: trial.suggest_float(PAN, *zone.pan),
              TILT: trial.suggest_float(TILT, *zone.tilt)}
    if zone.radius_searched:
        params[RADIUS] = trial.suggest_float(RADIUS, *zone.radius)
    return config.search.viewpoint(params)
