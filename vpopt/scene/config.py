"""``SceneConfig``: everything that decides what the camera sees, and so a run's cache key."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from vpopt.config import doc

#: The four target corners of the table's reachable area (paper Figs. 6 a, c, d, f), as
#: (x, y) in the robot base frame: near/far along +x, right/left along y.
CORNERS: dict[str, tuple[float, float]] = {
    "near_right": (0.35, -0.30),
    "near_left": (0.35, 0.30),
    "far_right": (0.65, -0.30),
    "far_left": (0.65, 0.30),
}

#: Every place a target may sit: the four table corners and, for the ``shelf`` scene
#: option, two of them raised 0.3 m (the sphere's bottom above the table top). A raised
#: target floats, like an object on a glass shelf: nothing in the image marks its height
#: but the sphere itself, so a view has to resolve height for the arm to stop there; on
#: the table a policy can simply push down to the floor (the paper's scene).
SITES: dict[str, tuple[float, float, float]] = {
    **{name: (x, y, 0.0) for name, (x, y) in CORNERS.items()},
    "near_left_shelf": (0.35, 0.30, 0.30),
    "far_right_shelf": (0.65, -0.30, 0.30),
}
#: ``SceneConfig(target_corners=SHELF_CORNERS)``: two targets on the table, two raised.
SHELF_CORNERS = ("near_right", "near_left_shelf", "far_right_shelf", "far_left")

VISUAL_DETAILS = ("stock", "simplified")
ROBOTS = ("kuka_iiwa",)


@dataclass(frozen=True)
class SceneConfig:
    """The reaching scene. Field docs are the study file's and the CLI's help."""

    robot: str = doc("arm from pybullet_data: kuka_iiwa (7-DoF)", default="kuka_iiwa")
    visual_detail: str = doc(
        "stock: the URDF's meshes; simplified: primitive links with the same silhouette "
        "(about 10x faster to render)",
        default="simplified",
    )
    image_size: int = doc("rendered image side in pixels (the VAE needs 64)", default=64)
    fov: float = doc("vertical field of view of the camera, degrees", default=45.0)
    look_at: tuple[float, float, float] = doc(
        "point the camera looks at (robot base frame, metres)", default=(0.4, 0.0, 0.25)
    )
    target_diameter: float = doc("target sphere diameter, metres", default=0.14)
    target_corners: tuple[str, ...] = doc(
        "which sites the target may occupy: the table corners (the paper), or raised "
        "ones such as near_left_shelf (SHELF_CORNERS: the shelf scene option)",
        default=tuple(CORNERS)
    )
    max_step: float = doc("largest end-effector displacement per frame, metres", default=0.05)
    episode_frames: int = doc("frames per episode (paper: 50)", default=50)

    def __post_init__(self) -> None:
        if self.robot not in ROBOTS:
            raise ValueError(f"unknown robot {self.robot!r}; allowed: {', '.join(ROBOTS)}")
        if self.visual_detail not in VISUAL_DETAILS:
            raise ValueError(
                f"unknown visual_detail {self.visual_detail!r}; "
                f"allowed: {', '.join(VISUAL_DETAILS)}"
            )
        if not isinstance(self.image_size, int) or not 16 <= self.image_size <= 1024:
            raise ValueError(
                f"image_size must be an integer in [16, 1024], got {self.image_size!r}"
            )
        if not 10.0 <= float(self.fov) <= 120.0:
            raise ValueError(f"fov must be in [10, 120] degrees, got {self.fov!r}")
        if not 0.01 <= float(self.target_diameter) <= 0.3:
            raise ValueError(
                f"target_diameter must be in [0.01, 0.3] metres, got {self.target_diameter!r}"
            )
        if not self.target_corners:
            raise ValueError("target_corners must name at least one corner")
        for c in self.target_corners:
            if c not in SITES:
                raise ValueError(f"unknown target corner {c!r}; allowed: {', '.join(SITES)}")
        if not 0.0 < float(self.max_step) <= 0.2:
            raise ValueError(f"max_step must be in (0, 0.2] metres, got {self.max_step!r}")
        if not isinstance(self.episode_frames, int) or self.episode_frames < 1:
            raise ValueError(
                f"episode_frames must be a positive integer, got {self.episode_frames!r}"
            )
        object.__setattr__(self, "look_at", tuple(float(v) for v in self.look_at))
        object.__setattr__(self, "target_corners", tuple(self.target_corners))

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["look_at"] = list(self.look_at)
        d["target_corners"] = list(self.target_corners)
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SceneConfig:
        from vpopt.config import replace_checked

        return replace_checked(cls(), dict(data))
