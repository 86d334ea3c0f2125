"""Target regions: the target can be anywhere in a box, a disc or a segment.

A scene may give ``[[target_regions]]`` instead of, or beside, its named targets. Each
region is a set of places for the target sphere's centre (world frame, metres; on the
table top a resting sphere's centre is one radius up, ``target_diameter / 2``):

- ``box``: ``low`` and ``high`` corners; a flat box (``low[2] == high[2]``) is a rectangle
  on a surface or floating at that height;
- ``disc``: a horizontal disc, ``centre`` and ``radius``;
- ``segment``: ``start`` to ``end``.

Draws are uniform over the region's extent (a disc by area). Three sets of targets come
from a region scene, each from its own random stream, so none depends on another:

- **rollouts** (VAE and MDN-RNN data): places dealt round-robin and shuffled, as named
  targets always were, each region place then drawing a point: from the run's data
  stream (``rollout_targets``);
- **fitness** (CMA-ES): the named targets, once each, then ``fitness_targets`` points
  dealt round-robin over the regions, drawn from the seed alone (``fitness_set``), so
  every candidate and every viewpoint of a seed meet the same targets: seeds stay paired;
- **held-out** (the logged evaluation that a score summarises, and the zero, oracle and
  blind references): ``heldout_targets`` points over the regions, drawn from a stream of
  the scene's alone (``heldout_set``): the same test targets for every seed and view.

A scene with no region keeps today's episodes: fitness and evaluation are its named
targets, one episode each, and nothing here is drawn (every committed key is unchanged).
No pybullet here (the reach and view checks are :mod:`vpopt.scene.validate`'s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from vpopt.config import doc
from vpopt.scene.parts import _numbers

REGION_SHAPES = ("box", "disc", "segment")
#: spawn keys of the fitness and held-out streams: apart from ``pipeline.streams``'s
#: children (0..4) and from the VAE retries' and variants' keys (1..999, 1000+)
FITNESS_KEY, HELDOUT_KEY = 7001, 7002
#: the held-out stream's entropy: one fixed test set per scene, whatever the seed
HELDOUT_ENTROPY = 20261225
#: two targets closer than this (metres) are the same target
SAME_TARGET = 1e-9
_RIM = 8  # points on a disc's rim that the reach and view checks try


@dataclass(frozen=True)
class TargetRegion:
    """A region the target sphere's centre may be anywhere in: a ``box`` (``low``,
    ``high``), a horizontal ``disc`` (``centre``, ``radius``) or a ``segment`` (``start``,
    ``end``), world frame, metres; on the table a resting sphere's centre is one radius
    up. Each rollout draws its target from the regions, each seed its CMA-ES fitness
    targets, the scene one held-out set that the score is taken on (the how-to: "The
    target can be anywhere here")."""

    name: str = doc("the region's name (in errors, records and the visibility report)")
    shape: str = doc(f"{', '.join(REGION_SHAPES)}")
    low: tuple[float, ...] = doc("box: lowest corner x, y, z, world frame, metres", default=())
    high: tuple[float, ...] = doc("box: highest corner x, y, z", default=())
    centre: tuple[float, ...] = doc("disc: its centre x, y, z (the disc is horizontal)",
                                    default=())
    radius: float = doc("disc: its radius, metres", default=0.0)
    start: tuple[float, ...] = doc("segment: one end x, y, z", default=())
    end: tuple[float, ...] = doc("segment: the other end x, y, z", default=())

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"a target region's name must be a non-empty string, "
                             f"got {self.name!r}")
        what = f"target region {self.name!r}"
        if self.shape not in REGION_SHAPES:
            raise ValueError(f"{what} shape must be one of {', '.join(REGION_SHAPES)}, "
                             f"got {self.shape!r}")
        needs = {"box": ("low", "high"), "disc": ("centre", "radius"),
                 "segment": ("start", "end")}[self.shape]
        for key in ("low", "high", "centre", "start", "end"):
            value = getattr(self, key)
            if key not in needs:
                if value:
                    raise ValueError(f"{what}: {key} is not a field of a {self.shape}; "
                                     f"a {self.shape} takes {' and '.join(needs)}")
                continue
            object.__setattr__(self, key, _numbers(f"{what} {key}", value, 3))
        if self.shape != "disc" and self.radius:
            raise ValueError(f"{what}: radius is a disc's field; a {self.shape} takes "
                             f"{' and '.join(needs)}")
        radius = float(self.radius)
        if not math.isfinite(radius) or radius < 0:
            raise ValueError(f"{what} radius must be a finite number >= 0, got {self.radius!r}")
        object.__setattr__(self, "radius", radius)
        if self.shape == "box" and not all(lo <= hi for lo, hi in zip(self.low, self.high,
                                                                       strict=True)):
            raise ValueError(f"{what}: low {list(self.low)} must be at or below high "
                             f"{list(self.high)} on every axis")
        if self.size() == 0.0:
            raise ValueError(f"{what} has zero size: for one place, use a target "
                             "([[targets]] with a position) instead")

    def size(self) -> float:
        """The region's largest extent, metres (0: a single point)."""
        if self.shape == "box":
            return float(max(h - lo for lo, h in zip(self.low, self.high, strict=True)))
        if self.shape == "disc":
            return 2.0 * self.radius
        return float(np.linalg.norm(np.subtract(self.end, self.start)))

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` uniform points, ``(n, 3)``; draws ``(n, 3)`` uniforms from ``rng``."""
        u = rng.random((n, 3))
        if self.shape == "box":
            lo = np.asarray(self.low)
            return lo + u * (np.asarray(self.high) - lo)
        if self.shape == "disc":
            r, a = self.radius * np.sqrt(u[:, 0]), 2.0 * np.pi * u[:, 1]
            c = np.asarray(self.centre)
            return np.stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a),
                             np.full(n, c[2])], axis=1)
        start = np.asarray(self.start)
        return start + u[:, :1] * (np.asarray(self.end) - start)

    def extreme_points(self) -> np.ndarray:
        """The points the reach, clearance and view checks try, ``(m, 3)``: a box's
        distinct corners, a disc's centre and 8 rim points, a segment's ends and middle."""
        if self.shape == "box":
            pts = {tuple(np.where([i >> k & 1 for k in range(3)], self.high, self.low))
                   for i in range(8)}
            return np.array(sorted(pts))
        if self.shape == "disc":
            a = 2.0 * np.pi * np.arange(_RIM) / _RIM
            c = np.asarray(self.centre)
            rim = np.stack([c[0] + self.radius * np.cos(a), c[1] + self.radius * np.sin(a),
                            np.full(_RIM, c[2])], axis=1)
            return np.vstack([c[None], rim])
        s, e = np.asarray(self.start), np.asarray(self.end)
        return np.array([s, (s + e) / 2.0, e])

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name, "shape": self.shape}
        for key in ("low", "high", "centre", "start", "end"):
            if getattr(self, key):
                out[key] = list(getattr(self, key))
        if self.shape == "disc":
            out["radius"] = self.radius
        return out

    @classmethod
    def from_dict(cls, data: Any) -> TargetRegion:
        return data if isinstance(data, TargetRegion) else cls(**dict(data))


def _region_points(regions: tuple[TargetRegion, ...], n: int,
                   rng: np.random.Generator) -> np.ndarray:
    """``n`` points dealt round-robin over ``regions`` (in order), each drawn in turn."""
    return np.vstack([regions[i % len(regions)].sample(rng, 1) for i in range(n)]
                     ) if n else np.empty((0, 3))


def rollout_targets(places: np.ndarray, named: np.ndarray,
                    regions: tuple[TargetRegion, ...],
                    rng: np.random.Generator) -> np.ndarray:
    """Each rollout's target centre, ``(R, 3)``: place ``p < len(named)`` is a named
    target's position, a later one region ``p - len(named)``'s draw (in rollout order)."""
    out = np.empty((len(places), 3))
    for r, p in enumerate(places):
        k = int(p) - len(named)
        out[r] = named[int(p)] if k < 0 else regions[k].sample(rng, 1)[0]
    return out


def fitness_set(named: np.ndarray, regions: tuple[TargetRegion, ...], k: int,
                seed: int) -> np.ndarray:
    """The seed's CMA-ES targets, ``(len(named) + k, 3)``: the named ones, then ``k``
    region points from the seed's fitness stream (no viewpoint enters it)."""
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(FITNESS_KEY,)))
    return np.vstack([np.asarray(named, float).reshape(-1, 3), _region_points(regions, k, rng)])


def heldout_set(regions: tuple[TargetRegion, ...], m: int) -> np.ndarray:
    """The scene's held-out targets, ``(m, 3)``: one fixed draw for every seed."""
    rng = np.random.default_rng(np.random.SeedSequence(HELDOUT_ENTROPY,
                                                       spawn_key=(HELDOUT_KEY,)))
    return _region_points(regions, m, rng)


def check_disjoint(fitness: np.ndarray, heldout: np.ndarray) -> None:
    """``ValueError`` if a held-out target is also a fitness target (the score would then
    reward memorising, not perceiving)."""
    if not len(fitness) or not len(heldout):
        return
    gaps = np.linalg.norm(heldout[:, None, :] - fitness[None, :, :], axis=2)
    i, j = np.unravel_index(np.argmin(gaps), gaps.shape)
    if gaps[i, j] < SAME_TARGET:
        raise ValueError(f"held-out target {i} at {list(np.round(heldout[i], 6))} is also "
                         f"fitness target {j}: the held-out set must not overlap the "
                         "fitness set")
