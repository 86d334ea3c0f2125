"""Scene files: a TOML file (``scenes/*.toml``) becomes a checked ``SceneConfig``.

    from vpopt.scene.files import load_scene
    scene = load_scene("scenes/occluded.toml")   # or load_scene("occluded"): a shipped name

Every field, unit and frame is in ``docs/scenes.md``. Sections: ``[robot]``,
``[camera]``, ``[camera_region]``, ``[episode]``, ``[target]``, ``[[targets]]``,
``[[target_regions]]`` (``vpopt.scene.regions``), ``[[obstacles]]``, and the top-level
``surface`` and ``description``. A field the file leaves out takes ``SceneConfig``'s
default, so ``scenes/paper.toml`` is exactly ``SceneConfig()`` and its runs keep their
keys.

Errors are one line, ``ValueError: <file>: <field>: <what is wrong>``, raised before
anything runs: an unknown field (the allowed ones listed), a wrong type, and the checks
of :mod:`vpopt.scene.validate` (URDF found, tip link known, targets reachable and in
view, obstacles clear of the arm).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

from vpopt.config import read_toml
from vpopt.scene.config import ROBOTS, SITES, SceneConfig
from vpopt.scene.parts import CameraRegion, Obstacle, Target
from vpopt.scene.regions import TargetRegion
from vpopt.scene.truth import WrittenTruth

#: The shipped scenes, ``scenes/<name>.toml`` at the top of a source checkout.
SCENES_DIR = Path(__file__).resolve().parents[2] / "scenes"

#: section -> {file key: SceneConfig field (or a loader-handled name), expected type}
SECTIONS: dict[str, dict[str, tuple[str, type]]] = {
    "robot": {"name": ("robot", str), "urdf": ("urdf", str),
              "visual_detail": ("visual_detail", str),
              "base_position": ("robot_base_position", list),
              "base_rpy": ("robot_base_rpy", list), "tip_link": ("tip_link", str),
              "home_joints": ("home_joints", list),
              "tip_orientation": ("tip_orientation", list),
              "workspace_low": ("workspace_low", list),
              "workspace_high": ("workspace_high", list)},
    "camera": {"look_at": ("look_at", list), "fov": ("fov", float),
               "radius": ("radius", float), "image_size": ("image_size", int)},
    "camera_region": {"pan": ("pan", list), "tilt": ("tilt", list), "radius": ("radius", list)},
    "episode": {"frames": ("episode_frames", int), "max_step": ("max_step", float)},
    "target": {"diameter": ("target_diameter", float),
               "fitness_targets": ("fitness_targets", int),
               "heldout_targets": ("heldout_targets", int)},
}
TOP_LEVEL = {"description": str, "surface": str}
#: What the file keys that are not a SceneConfig field of their own mean (the reference
#: docs read them; the other keys' help is their field's).
KEY_HELP = {
    "description": "one line saying what the scene is for (not part of the run key)",
    "robot.urdf": "path of your own URDF file, relative to the scene file; instead of name",
    "camera.radius": "a fixed camera distance, metres (the same as camera_region.radius "
                     "= [r, r]; give one of them)",
}
LISTS = {"targets": ("name", "position"),
         "obstacles": tuple(f.name for f in dataclasses.fields(Obstacle)),
         "target_regions": tuple(f.name for f in dataclasses.fields(TargetRegion))}


def scene_path(name_or_path: str | os.PathLike) -> Path:
    """A scene file's path: the path itself if it exists, else a shipped scene's name."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    shipped = SCENES_DIR / f"{name_or_path}.toml"
    if shipped.is_file():
        return shipped
    names = ", ".join(shipped_scenes()) or "none found"
    raise ValueError(f"no scene file {str(name_or_path)!r}, and no shipped scene of that name "
                     f"(shipped: {names})")


def shipped_scenes() -> list[str]:
    return sorted(p.stem for p in SCENES_DIR.glob("*.toml"))


def _typed(where: str, value: Any, expected: type) -> Any:
    if expected is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if not isinstance(value, expected) or (isinstance(value, bool) and expected is not bool):
        raise ValueError(f"{where}: expected {expected.__name__}, got {value!r}")
    if expected is list and not all(isinstance(v, int | float) and not isinstance(v, bool)
                                    for v in value):
        raise ValueError(f"{where}: expected a list of numbers, got {value!r}")
    return value


def _table(where: str, table: Any, allowed: dict[str, Any] | tuple[str, ...]) -> dict:
    if not isinstance(table, dict):
        raise ValueError(f"{where}: expected a table, got {table!r}")
    for key in table:
        if key not in allowed:
            field = f"{where}.{key}" if where else key
            raise ValueError(f"{field}: unknown field; allowed: {', '.join(allowed)}")
    return table


#: file keys the loader resolves itself rather than passing to SceneConfig
LOADER_KEYS = ("robot.urdf", "camera.radius", "camera_region.pan", "camera_region.tilt",
               "camera_region.radius")


def _sections(data: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """SceneConfig fields from the scalar sections, and the ``LOADER_KEYS`` values."""
    fields: dict[str, Any] = {}
    loader: dict[str, Any] = {}
    for section, keys in SECTIONS.items():
        table = _table(section, data.get(section, {}), keys)
        for key, value in table.items():
            field, expected = keys[key]
            value = _typed(f"{section}.{key}", value, expected)
            if f"{section}.{key}" in LOADER_KEYS:
                loader[f"{section}.{key}"] = value
            else:
                fields[field] = tuple(value) if isinstance(value, list) else value
    return fields, loader


def _targets(entries: Any, diameter: float) -> dict[str, Any]:
    """``target_corners`` if every entry is a named table site, else ``targets`` (a site
    among positions becomes its position: the same centre the site task computes)."""
    from vpopt.scene.task import site_position

    if not isinstance(entries, list) or not entries:
        raise ValueError(f"targets: expected a non-empty [[targets]] list, got {entries!r}")
    tables = [_table(f"targets[{i}]", e, LISTS["targets"]) for i, e in enumerate(entries)]
    for i, t in enumerate(tables):
        if "name" not in t:
            raise ValueError(f"targets[{i}]: a target needs a name")
        if "position" not in t and t["name"] not in SITES:
            raise ValueError(f"targets[{i}].name: {t['name']!r} is not a table site "
                             f"({', '.join(SITES)}), so it needs a position")
    if all("position" not in t for t in tables):
        return {"target_corners": tuple(t["name"] for t in tables)}
    out = []
    for i, t in enumerate(tables):
        position = t.get("position")
        if position is None:
            position = tuple(site_position(t["name"], diameter / 2.0))
        try:
            out.append(Target(t["name"], position))
        except ValueError as exc:
            raise ValueError(f"targets[{i}]: {exc}") from None
    return {"targets": tuple(out)}


def _robot(fields: dict[str, Any], loader: dict[str, Any], folder: Path) -> None:
    urdf = loader.get("robot.urdf")
    if urdf is None:
        if fields.get("robot", "kuka_iiwa") not in ROBOTS:
            raise ValueError(f"robot.name: unknown arm {fields['robot']!r}; allowed: "
                             f"{', '.join(ROBOTS)} (or give robot.urdf, a URDF file)")
        return
    if "robot" in fields:
        raise ValueError("robot: give name (a pybullet_data arm) or urdf (a file), not both")
    path = (folder / urdf).resolve()
    if not path.is_file():
        raise ValueError(f"robot.urdf: URDF file {urdf!r} not found (looked for {path})")
    fields["robot"] = str(path)


def _camera(fields: dict[str, Any], loader: dict[str, Any]) -> None:
    region = {key.split(".", 1)[1]: value for key, value in loader.items()
              if key.startswith("camera_region.")}
    if "camera.radius" in loader:
        if "radius" in region:
            raise ValueError("camera.radius (a fixed radius) and camera_region.radius (a "
                             "searched range) exclude each other: give one")
        region["radius"] = [loader["camera.radius"]] * 2
    if region:
        try:
            fields["camera_region"] = CameraRegion(**region)
        except ValueError as exc:
            raise ValueError(f"camera_region: {exc}") from None


def scene_from_dict(data: dict[str, Any], folder: Path = Path(".")) -> SceneConfig:
    """The ``SceneConfig`` of a parsed scene file (``folder``: where relative paths start).

    ``ValueError`` messages name the field; :func:`load_scene` prefixes the file."""
    _table("", data, [*TOP_LEVEL, *SECTIONS, *LISTS, "known_truth"])
    if "known_truth" in data:  # checked here, kept apart from the scene (vpopt.scene.truth)
        WrittenTruth.from_table(data["known_truth"])
    fields, loader = _sections(data)
    for key, expected in TOP_LEVEL.items():
        if key in data:
            _typed(key, data[key], expected)
    if "surface" in data:
        fields["surface"] = data["surface"]
    if "targets" in data:
        diameter = fields.get("target_diameter", SceneConfig().target_diameter)
        fields.update(_targets(data["targets"], diameter))
    for key, part in (("obstacles", Obstacle), ("target_regions", TargetRegion)):
        if key in data:
            if not isinstance(data[key], list):
                raise ValueError(f"{key}: expected a [[{key}]] list, got {data[key]!r}")
            fields[key] = tuple(_part(key, part, i, o) for i, o in enumerate(data[key]))
    _robot(fields, loader, folder)
    _camera(fields, loader)
    try:
        return SceneConfig(**fields)
    except (TypeError, ValueError) as exc:
        raise ValueError(str(exc)) from None


def _part(key: str, part: type, i: int, table: Any) -> Any:
    """Entry ``i`` of a ``[[key]]`` list as a ``part`` (``Obstacle``, ``TargetRegion``)."""
    table = _table(f"{key}[{i}]", table, LISTS[key])
    try:
        return part(**table)
    except TypeError:
        missing = [f.name for f in dataclasses.fields(part)
                   if f.default is dataclasses.MISSING and f.name not in table]
        raise ValueError(f"{key}[{i}]: missing {', '.join(missing)}") from None
    except ValueError as exc:
        raise ValueError(f"{key}[{i}]: {exc}") from None


def load_truth(name_or_path: str | os.PathLike) -> WrittenTruth | None:
    """A scene file's ``[known_truth]`` (``vpopt.scene.truth``), or ``None`` without one."""
    path = scene_path(name_or_path)
    _, data = read_toml(path, "scene")
    if "known_truth" not in data:
        return None
    try:
        return WrittenTruth.from_table(data["known_truth"])
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def load_scene(name_or_path: str | os.PathLike, validate: bool = True) -> SceneConfig:
    """Read, build and (unless ``validate=False``) check a scene file; see the module doc."""
    path = scene_path(name_or_path)
    _, data = read_toml(path, "scene")
    try:
        scene = scene_from_dict(data, path.parent)
        if validate:
            from vpopt.scene.validate import check_scene

            check_scene(scene)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    return scene
