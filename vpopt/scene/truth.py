"""A scene's written known truth: the ``[known_truth]`` table of a scene file.

A known-truth scene is built so that one view must do worse than another. The standards
ask that the expected ordering and effect be written into the scene file before its runs;
this table is that statement in a form code can read (the validity benchmark and the
tests read it, so the truth is stated once)::

    [known_truth]
    cue = "depth"             # what the worse view cannot convey
    better = [90.0, 15.0]     # pan, tilt (degrees) of the view that should score higher
    worse = [0.0, 15.0]
    effect = 3.95             # reward units the geometry predicts (an upper bound)
    written = "2026-12-25"    # before any run

It is not part of the scene's run key (:class:`~vpopt.scene.config.SceneConfig` never
sees it): writing down what a scene should show changes nothing the scene computes.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

from vpopt.config import doc
from vpopt.scene.viewpoint import Viewpoint

CUES = ("depth", "height", "size", "occlusion")


@dataclass(frozen=True)
class WrittenTruth:
    """What a known-truth scene is built to show: ``better`` scores above ``worse`` by up
    to ``effect`` reward units, because ``worse`` cannot convey ``cue``."""

    cue: str = doc(f"what the worse view cannot convey: {', '.join(CUES)}")
    better: tuple[float, float] = doc("pan and tilt (degrees) of the view that should score "
                                      "higher")
    worse: tuple[float, float] = doc("pan and tilt of the view that should score lower")
    effect: float = doc("the difference the geometry predicts, reward units (for a "
                        "perception truth the pixel-limited oracle's loss, an upper bound)")
    written: str = doc("the date it was written, YYYY-MM-DD: before any of its runs")

    def __post_init__(self) -> None:
        if self.cue not in CUES:
            raise ValueError(f"known_truth.cue must be one of {', '.join(CUES)}, "
                             f"got {self.cue!r}")
        for key in ("better", "worse"):
            value = getattr(self, key)
            try:
                pan, tilt = (float(v) for v in value)
            except (TypeError, ValueError):
                raise ValueError(f"known_truth.{key} must be [pan, tilt] in degrees, "
                                 f"got {value!r}") from None
            Viewpoint(pan, tilt)  # a tilt outside (0, 90] is refused, naming it
            object.__setattr__(self, key, (pan, tilt))
        if self.better == self.worse:
            raise ValueError(f"known_truth.better and worse are the same view {self.better}")
        if not isinstance(self.effect, int | float) or not math.isfinite(self.effect) \
                or self.effect <= 0:
            raise ValueError(f"known_truth.effect must be a number > 0 (reward units), "
                             f"got {self.effect!r}")
        if not isinstance(self.written, str) or not re.fullmatch(r"\d{4}-\d{2}-\d{2}",
                                                                  self.written):
            raise ValueError(f"known_truth.written must be a date YYYY-MM-DD, "
                             f"got {self.written!r}")

    def views(self, radius: float) -> tuple[Viewpoint, Viewpoint]:
        """``(worse, better)`` at ``radius``."""
        return Viewpoint(*self.worse, radius), Viewpoint(*self.better, radius)

    @classmethod
    def from_table(cls, table: Any) -> WrittenTruth:
        if not isinstance(table, dict):
            raise ValueError(f"known_truth: expected a table, got {table!r}")
        names = [f for f in cls.__dataclass_fields__]
        unknown = sorted(set(table) - set(names))
        if unknown:
            raise ValueError(f"known_truth.{unknown[0]}: unknown field; allowed: "
                             f"{', '.join(names)}")
        missing = [n for n in names if n not in table]
        if missing:
            raise ValueError(f"known_truth: missing {', '.join(missing)}")
        return cls(**table)
