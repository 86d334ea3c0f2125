"""The ``[fidelities]`` rules that need the rest of the study file (zone, sampler, objective).

:class:`vpopt.study.config.FidelityConfig` checks its own table; the checks here need the
other tables too and run in ``StudyConfig.__post_init__``, so a bad file is refused before
any database is opened. This module imports neither Optuna nor scikit-learn.
"""

from __future__ import annotations

import math
from typing import Any

from vpopt.experiment.files import require
from vpopt.search.space import Zone

#: How the search's model may use a screen rung (docs/search.md, "Multi-fidelity").
FIDELITY_USES = ("prior-mean",)
#: The screen's interpolant conditions on every point (an n x n Cholesky factor).
MAX_SCREEN_POINTS = 4096
#: The fewest screen points whatever the zone (a GP fit of three hyperparameters).
MIN_SCREEN_POINTS = 16


def zone_area(zone: Zone) -> float:
    """The zone's solid angle in steradians: pan span (radians) x (sin tilt_hi - sin tilt_lo)."""
    lo, hi = (math.radians(t) for t in zone.tilt)
    return math.radians(zone.pan[1] - zone.pan[0]) * (math.sin(hi) - math.sin(lo))


def screen_minimum(zone: Zone, lengthscale_deg: float) -> int:
    """The fewest screen points that resolve features of ``lengthscale_deg`` in ``zone``.

    ``n`` area-uniform points on a zone of solid angle ``A`` (:func:`zone_area`) are
    ``h = sqrt(A / n)`` radians apart on average. A smooth interpolant of them cannot show
    a feature narrower than ``h``, and the search looks for features down to the
    sampler's ``explore_lengthscale`` ``l`` (the global step's length scale, "the
    smallest feature it looks for"), so ``h <= l``::

        n >= A / l^2   (l in radians), and n >= 16

    The default zone (pan 360, tilt 10-85: 5.17 sr) with ``l = 15`` degrees needs 76
    points; 512 points are 5.8 degrees apart.
    """
    need = zone_area(zone) / math.radians(lengthscale_deg) ** 2
    return max(MIN_SCREEN_POINTS, math.ceil(need - 1e-9))


def check_study_fidelities(fid: Any, sampler: str, explore_lengthscale: float,
                           objective: str, zone: Zone) -> None:
    """``ValueError`` naming the ``fidelities.*`` field a study with a screen gets wrong."""
    use, decision, points = fid.use, fid.decision, fid.screen_points
    require(sampler == "sphere-gp",
            f"fidelities.use: {use!r} is the sphere-gp sampler's model; sampler "
            f"{sampler!r} cannot use a screen (set sampler.name = \"sphere-gp\" or remove "
            "[fidelities])")
    require(decision in ("objective", objective),
            f"fidelities.decision {decision!r} differs from the study's objective "
            f"{objective!r}: the decision rung is the objective the trials and the confirm "
            "stage run (write decision = \"objective\")")
    least = screen_minimum(zone, explore_lengthscale)
    require(points >= least,
            f"fidelities.screen_points must be >= {least} for this zone, got {points!r}: "
            f"the screen's points must be no farther apart than sampler.explore_lengthscale "
            f"({explore_lengthscale:g} degrees, the smallest feature the search looks for), "
            "so n >= zone area / lengthscale^2 (vpopt.study.fidelity_checks.screen_minimum)")
