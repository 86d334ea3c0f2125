"""``SceneConfig``: everything that decides what the camera sees, and so a run's cache key.

A scene is usually written as a file (``scenes/*.toml``, read by :mod:`vpopt.scene.files`);
this is what a file becomes. It imports no pybullet: checks that need the simulator (the
tip link exists, targets are reachable and in view) are in :mod:`vpopt.scene.validate`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from dataclasses import dataclass
from typing import Any

from vpopt.config import doc
from vpopt.scene.parts import CameraRegion, Obstacle, Target
from vpopt.scene.regions import TargetRegion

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
#: Arms shipped by ``pybullet_data`` that vpopt knows (their specs: ``vpopt.scene.robot``).
ROBOTS = ("kuka_iiwa", "franka_panda")
SURFACES = ("table", "floor")

#: The fields every run key has carried since the first committed run: always in
#: ``to_dict()``. Every later field is written only when it differs from its default, so
#: the paper's and the shelf scene's keys (and every committed run) stay what they were.
KEYED_ALWAYS = ("robot", "visual_detail", "image_size", "fov", "look_at", "target_diameter",
                "target_corners", "max_step", "episode_frames")


def _floats(value: Any) -> tuple[float, ...]:
    return tuple(float(v) for v in value)


def urdf_sha256(path: str) -> str:
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


@dataclass(frozen=True)
class SceneConfig:
    """The reaching scene. Field docs are the study file's and the CLI's help.

    Run-key rule: :meth:`to_dict` is hashed into every run's key, so it must carry every
    field that can change a result, and must not change for scenes that exist. The fields
    of ``KEYED_ALWAYS`` are always written; every other field is written only when it is
    not at its default. A new field must therefore have a default that reproduces the
    scene as it was before the field existed, and must be added here, not to
    ``KEYED_ALWAYS``.
    """

    robot: str = doc("arm: kuka_iiwa (7-DoF), franka_panda (7-DoF, from pybullet_data), or "
                     "the path of a URDF file", default="kuka_iiwa")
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
        "ones such as near_left_shelf (SHELF_CORNERS: the shelf scene option); empty "
        "when targets are given as positions",
        default=tuple(CORNERS)
    )
    max_step: float = doc("largest end-effector displacement per frame, metres", default=0.05)
    episode_frames: int = doc("frames per episode (paper: 50)", default=50)
    targets: tuple[Target, ...] = doc(
        "targets as named positions of the sphere's centre (world frame, metres), instead "
        "of target_corners", default=())
    target_regions: tuple[TargetRegion, ...] = doc(
        "regions the target may be anywhere in (box, disc, segment; vpopt.scene.regions), "
        "instead of or beside named targets", default=())
    fitness_targets: int = doc(
        "with target_regions: region points in each seed's CMA-ES fitness set (K), drawn "
        "from the seed alone, so every candidate and viewpoint of a seed meet them",
        default=4)
    heldout_targets: int = doc(
        "with target_regions: region points of the held-out set the logged evaluation (the "
        "score) and the references use; one draw for the scene, apart from every fitness "
        "set", default=16)
    surface: str = doc("what the robot stands on: table (the paper's) or floor",
                       default="table")
    obstacles: tuple[Obstacle, ...] = doc("static boxes and cylinders (vpopt.scene.parts."
                                          "Obstacle)", default=())
    robot_base_position: tuple[float, float, float] = doc(
        "robot base position, world frame, metres", default=(0.0, 0.0, 0.0))
    robot_base_rpy: tuple[float, float, float] = doc(
        "robot base roll, pitch, yaw, degrees", default=(0.0, 0.0, 0.0))
    tip_link: str = doc("name of the URDF link whose origin is the tip (default: the "
                        "robot's own)", default="")
    home_joints: tuple[float, ...] = doc(
        "start angles of the movable joints in URDF order, radians (default: the robot's "
        "own)", default=())
    tip_orientation: tuple[float, ...] = doc(
        "tip orientation IK holds, quaternion x, y, z, w (default: the robot's own; tool "
        "down (0, 1, 0, 0) for a URDF)", default=())
    workspace_low: tuple[float, ...] = doc(
        "lower corner of the box the tip is kept in, world frame, metres (default: the "
        "robot's own)", default=())
    workspace_high: tuple[float, ...] = doc("upper corner of that box", default=())
    urdf_sha256: str = doc("sha256 of a URDF robot file's content (computed; checked if "
                           "given)", default="")
    camera_region: CameraRegion = doc("where the camera may go: pan, tilt and radius ranges "
                                      "(the study's search space)",
                                      default_factory=CameraRegion)

    def __post_init__(self) -> None:
        self._check_robot()
        self._check_camera_and_episode()
        self._check_targets()
        if self.surface not in SURFACES:
            raise ValueError(f"unknown surface {self.surface!r}; allowed: {', '.join(SURFACES)}")
        obstacles = tuple(Obstacle.from_dict(o) for o in self.obstacles)
        names = [o.name for o in obstacles]
        if len(set(names)) != len(names):
            raise ValueError(f"obstacle names must be unique, got {names}")
        object.__setattr__(self, "obstacles", obstacles)
        object.__setattr__(self, "camera_region", CameraRegion.from_dict(self.camera_region))
        object.__setattr__(self, "look_at", tuple(float(v) for v in self.look_at))

    def _check_robot(self) -> None:
        if self.robot not in ROBOTS and not str(self.robot).endswith(".urdf"):
            raise ValueError(f"unknown robot {self.robot!r}; allowed: {', '.join(ROBOTS)}, or "
                             "the path of a .urdf file")
        if self.visual_detail not in VISUAL_DETAILS:
            raise ValueError(
                f"unknown visual_detail {self.visual_detail!r}; "
                f"allowed: {', '.join(VISUAL_DETAILS)}"
            )
        for name, n in (("robot_base_position", 3), ("robot_base_rpy", 3),
                        ("tip_orientation", 4), ("workspace_low", 3), ("workspace_high", 3)):
            value = _floats(getattr(self, name))
            if value and len(value) != n:
                raise ValueError(f"{name} must be {n} numbers, got {list(value)}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "home_joints", _floats(self.home_joints))
        if bool(self.workspace_low) != bool(self.workspace_high) or (
                self.workspace_low and not all(
                    lo < hi for lo, hi in zip(self.workspace_low, self.workspace_high,
                                              strict=True))):
            raise ValueError(f"workspace_low {list(self.workspace_low)} must be below "
                             f"workspace_high {list(self.workspace_high)} on every axis")
        if self.robot in ROBOTS:
            if self.urdf_sha256:
                raise ValueError(f"urdf_sha256 is for a URDF file, not robot {self.robot!r}")
            return
        if not os.path.isfile(self.robot):
            raise ValueError(f"robot URDF {self.robot!r} not found")
        digest = urdf_sha256(self.robot)
        if self.urdf_sha256 and self.urdf_sha256 != digest:
            raise ValueError(f"robot URDF {self.robot!r} changed: its sha256 is {digest}, "
                             f"the scene records {self.urdf_sha256}")
        object.__setattr__(self, "urdf_sha256", digest)

    def _check_camera_and_episode(self) -> None:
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
        if not 0.0 < float(self.max_step) <= 0.2:
            raise ValueError(f"max_step must be in (0, 0.2] metres, got {self.max_step!r}")
        if not isinstance(self.episode_frames, int) or self.episode_frames < 1:
            raise ValueError(
                f"episode_frames must be a positive integer, got {self.episode_frames!r}"
            )

    def _check_targets(self) -> None:
        targets = tuple(Target.from_dict(t) for t in self.targets)
        regions = tuple(TargetRegion.from_dict(r) for r in self.target_regions)
        corners = tuple(self.target_corners)
        if regions and not targets and corners == tuple(CORNERS):
            corners = ()  # regions replace the default corners, as positions do
        if targets:
            # positions replace the sites: the default corners give way, others conflict
            if corners and corners != tuple(CORNERS):
                raise ValueError("give targets (positions) or target_corners (sites), not both")
            corners = ()
            names = [t.name for t in targets]
            if len(set(names)) != len(names):
                raise ValueError(f"target names must be unique, got {names}")
        elif not corners and not regions:
            raise ValueError("target_corners must name at least one corner")
        for c in corners:
            if c not in SITES:
                raise ValueError(f"unknown target corner {c!r}; allowed: {', '.join(SITES)}")
        object.__setattr__(self, "targets", targets)
        object.__setattr__(self, "target_corners", corners)
        object.__setattr__(self, "target_regions", regions)
        self._check_region_sets()

    def _check_region_sets(self) -> None:
        names = [*(t.name for t in self.targets), *self.target_corners,
                 *(r.name for r in self.target_regions)]
        if len(set(names)) != len(names):
            raise ValueError(f"target and region names must be unique, got {names}")
        for key in ("fitness_targets", "heldout_targets"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{key} must be an integer >= 1, got {value!r}")
            if not self.target_regions and value != getattr(_DEFAULTS, key):
                raise ValueError(f"{key} applies to target_regions, and this scene has none")

    # --- the targets, by index ---------------------------------------------------------
    @property
    def n_targets(self) -> int:
        """How many places the target may be (named targets, then regions); rollouts
        index them 0..n-1 (a region's rollouts each draw a point of it)."""
        return len(self.named_targets) + len(self.target_regions)

    @property
    def has_regions(self) -> bool:
        """Whether the target can be anywhere in a region (``vpopt.scene.regions``)."""
        return bool(self.target_regions)

    @property
    def named_targets(self) -> tuple[str, ...]:
        """The names of the fixed targets (positions or table sites), in index order."""
        return tuple(t.name for t in self.targets) or self.target_corners

    @property
    def target_names(self) -> tuple[str, ...]:
        """Every place's name: the named targets, then the regions."""
        return self.named_targets + tuple(r.name for r in self.target_regions)

    def target_index(self, name: str) -> int:
        """Index of the target called ``name``; ``ValueError`` listing the names if none."""
        if name not in self.target_names:
            raise ValueError(f"target {name!r} is not in this scene; "
                             f"allowed: {', '.join(self.target_names)}")
        return self.target_names.index(name)

    # --- the run key -------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The scene for the run key and the records; see the class doc for the rule."""
        d: dict[str, Any] = {name: getattr(self, name) for name in KEYED_ALWAYS}
        d["look_at"] = list(self.look_at)
        d["target_corners"] = list(self.target_corners)
        default = SceneConfig()
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name in KEYED_ALWAYS or value == getattr(default, f.name):
                continue
            if f.name in ("targets", "obstacles", "target_regions"):
                d[f.name] = [item.to_dict() for item in value]
            elif f.name == "camera_region":
                d[f.name] = value.to_dict()
            else:
                d[f.name] = list(value) if isinstance(value, tuple) else value
        return d

    def result_dict(self) -> dict[str, Any]:
        """What of the scene can change a run's numbers: :meth:`to_dict` without the camera
        region, which only says where a study may put the camera. Run keys hash this, so
        two scenes that differ only in their allowed region share their runs."""
        return {k: v for k, v in self.to_dict().items() if k != "camera_region"}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SceneConfig:
        from vpopt.config import replace_checked

        data = dict(data)
        for name, part in (("targets", Target), ("obstacles", Obstacle),
                           ("target_regions", TargetRegion)):
            if name in data:
                data[name] = tuple(part.from_dict(item) for item in data[name])
        if "camera_region" in data:
            data["camera_region"] = CameraRegion.from_dict(data["camera_region"])
        return replace_checked(cls(), data)


class _FieldDefaults:
    """``SceneConfig``'s field defaults without building one (its checks use them)."""

    def __getattr__(self, name: str) -> Any:
        field = SceneConfig.__dataclass_fields__[name]
        return field.default


_DEFAULTS = _FieldDefaults()
