"""The small frozen values a scene is made of: a target, an obstacle, the camera region.

Each checks itself on construction (one-line ``ValueError`` naming the field and the
value), and has ``to_dict``/``from_dict`` for the run key and the records. Positions are
metres in the world frame (the table frame: origin on the table top under the default
robot base, x forward over the table, y to the robot's left, z up); angles are degrees.
No pybullet here: :mod:`vpopt.scene.config` imports this, and so does every loader.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from vpopt.config import doc

SHAPES = ("box", "cylinder")


def _numbers(what: str, value: Any, n: int) -> tuple[float, ...]:
    """``value`` as ``n`` finite floats, or a ``ValueError`` naming ``what``."""
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be {n} numbers, got {value!r}") from None
    if len(out) != n or not all(math.isfinite(v) for v in out):
        raise ValueError(f"{what} must be {n} finite numbers, got {value!r}")
    return out


def _range(what: str, value: Any) -> tuple[float, float]:
    lo, hi = _numbers(what, value, 2)
    if lo > hi:
        raise ValueError(f"{what} must be [low, high] with low <= high, got {list(value)}")
    return lo, hi


@dataclass(frozen=True)
class Target:
    """A named place the target sphere's centre may be put (world frame, metres)."""

    name: str = doc("the target's name: a table site (near_right, ...) needs no position")
    position: tuple[float, float, float] = doc(
        "the sphere's centre, world frame, metres (x, y, z)")

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"a target's name must be a non-empty string, got {self.name!r}")
        position = _numbers(f"target {self.name!r} position", self.position, 3)
        object.__setattr__(self, "position", position)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "position": list(self.position)}

    @classmethod
    def from_dict(cls, data: Any) -> Target:
        return data if isinstance(data, Target) else cls(**dict(data))


@dataclass(frozen=True)
class Obstacle:
    """A static box or cylinder in the scene.

    ``size`` is the box's full edge lengths ``(x, y, z)`` in its own frame, or the
    cylinder's ``(diameter, height)`` (its axis is its local z). ``rpy`` turns it (roll,
    pitch, yaw in degrees about the world x, y, z axes, URDF's convention) about its
    centre ``position``. A colliding obstacle is opaque to :func:`vpopt.scene.visibility.
    visible_targets` and may not overlap the robot's home pose; a visual-only one is only
    drawn. Neither stops the arm: the scene is kinematic (joints set by IK, no contacts).
    """

    name: str = doc("the obstacle's name (in errors and the visibility report)")
    shape: str = doc(f"{' or '.join(SHAPES)}")
    position: tuple[float, float, float] = doc("its centre, world frame, metres (x, y, z)")
    size: tuple[float, ...] = doc("box: full edge lengths x, y, z in its own frame; "
                                  "cylinder: diameter, height (axis: its local z); metres")
    rgba: tuple[float, float, float, float] = doc("colour, red, green, blue, alpha in [0, 1]",
                                                  default=(0.35, 0.35, 0.4, 1.0))
    rpy: tuple[float, float, float] = doc("roll, pitch, yaw about the world x, y, z axes, "
                                          "degrees, about its centre", default=(0.0, 0.0, 0.0))
    collides: bool = doc("true: opaque to the visibility rays and kept clear of the arm's "
                         "home pose; false: only drawn", default=True)

    def __post_init__(self) -> None:
        what = f"obstacle {self.name!r}"
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"an obstacle's name must be a non-empty string, got {self.name!r}")
        if self.shape not in SHAPES:
            raise ValueError(f"{what} shape must be one of {', '.join(SHAPES)}, got {self.shape!r}")
        n = 3 if self.shape == "box" else 2
        size = _numbers(f"{what} size ({'x, y, z' if n == 3 else 'diameter, height'})",
                        self.size, n)
        if min(size) <= 0.0:
            raise ValueError(f"{what} size must be > 0 metres, got {list(self.size)}")
        rgba = _numbers(f"{what} rgba", self.rgba, 4)
        if not all(0.0 <= c <= 1.0 for c in rgba):
            raise ValueError(f"{what} rgba must be in [0, 1], got {list(self.rgba)}")
        if not isinstance(self.collides, bool):
            raise ValueError(f"{what} collides must be true or false, got {self.collides!r}")
        object.__setattr__(self, "position", _numbers(f"{what} position", self.position, 3))
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "rgba", rgba)
        object.__setattr__(self, "rpy", _numbers(f"{what} rpy", self.rpy, 3))

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "shape": self.shape, "position": list(self.position),
                "size": list(self.size), "rgba": list(self.rgba), "rpy": list(self.rpy),
                "collides": self.collides}

    @classmethod
    def from_dict(cls, data: Any) -> Obstacle:
        return data if isinstance(data, Obstacle) else cls(**dict(data))


@dataclass(frozen=True)
class CameraRegion:
    """Where a camera may go: pan and tilt ranges (degrees) and a radius range (metres).

    The study's search space (``radius`` is searched when ``low < high``, else fixed).
    Pan follows :class:`~vpopt.scene.viewpoint.Viewpoint`: a range spanning 360 degrees
    wraps around; tilt is above the table plane, ``0 < low <= high <= 90``.
    """

    pan: tuple[float, float] = doc("pan range [low, high], degrees; spanning 360 it wraps "
                                   "around", default=(0.0, 360.0))
    tilt: tuple[float, float] = doc("tilt range [low, high] above the table plane, degrees, "
                                    "0 < low <= high <= 90", default=(10.0, 85.0))
    radius: tuple[float, float] = doc("camera distance range [low, high], metres; searched "
                                      "when low < high", default=(1.8, 1.8))

    def __post_init__(self) -> None:
        pan, tilt = _range("camera region pan", self.pan), _range("camera region tilt", self.tilt)
        radius = _range("camera region radius", self.radius)
        if not (pan[0] >= -360.0 and pan[1] <= pan[0] + 360.0):
            raise ValueError(f"camera region pan must satisfy -360 <= low <= high <= low + 360, "
                             f"got {list(self.pan)}")
        if not 0.0 < tilt[0] <= tilt[1] <= 90.0:
            raise ValueError(f"camera region tilt must satisfy 0 < low <= high <= 90 degrees, "
                             f"got {list(self.tilt)}")
        if radius[0] <= 0.0:
            raise ValueError(f"camera region radius must be > 0 metres, got {list(self.radius)}")
        object.__setattr__(self, "pan", pan)
        object.__setattr__(self, "tilt", tilt)
        object.__setattr__(self, "radius", radius)

    @property
    def radius_searched(self) -> bool:
        return self.radius[1] > self.radius[0]

    def grid(self, n_pan: int, n_tilt: int) -> tuple[list[float], list[float]]:
        """``n_pan`` pans and ``n_tilt`` tilts spread over the region, ends included (a
        periodic pan range leaves out its upper end, the same camera as the lower)."""
        periodic = self.pan[1] - self.pan[0] >= 360.0 - 1e-9
        step = (self.pan[1] - self.pan[0]) / (n_pan if periodic else max(n_pan - 1, 1))
        pans = [self.pan[0] + i * step for i in range(n_pan)]
        t_step = (self.tilt[1] - self.tilt[0]) / max(n_tilt - 1, 1)
        return pans, [self.tilt[0] + j * t_step for j in range(n_tilt)]

    def to_dict(self) -> dict[str, Any]:
        return {"pan": list(self.pan), "tilt": list(self.tilt), "radius": list(self.radius)}

    @classmethod
    def from_dict(cls, data: Any) -> CameraRegion:
        return data if isinstance(data, CameraRegion) else cls(**dict(data))
