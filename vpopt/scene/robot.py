"""The KUKA LBR iiwa 7-DoF arm, with stock or simplified visual geometry.

Why KUKA iiwa rather than the Franka Panda: measured on the 2-core machine with
ER_TINY_RENDERER at 64x64, stock iiwa meshes render about 190-250 frames/s and the stock
Panda about 40 (its visual meshes have about 100k triangles), and rendering is the cost
floor of every run. ``visual_detail="simplified"`` goes further: each link is drawn as a
cylinder from its joint to the next joint, with the stock link colours, which keeps the
arm's silhouette at a tenth of the cost (about 2,200 frames/s measured).

The simplified URDF is generated from the stock one (same joints, limits and frames, so
kinematics and IK are identical; only ``<visual>`` changes and ``<collision>`` is dropped,
since the scene is kinematic).
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
from functools import lru_cache

import numpy as np

from vpopt.scene.sim import Simulator, data_path

STOCK_URDF = "kuka_iiwa/model.urdf"
#: Link 7's frame is the flange; the tool tip is this far along its z axis.
TIP_LINK = 6
#: Joint angles of the start pose (same every episode): the IK solution, tool down, for the
#: tip at (0.5, 0, 0.5) m, above the middle of the four corners. Chosen so the arm occludes
#: no target corner from the paper's six viewpoints (an earlier, lower pose hid one at e).
HOME = (0.0, 0.3415, 0.0, -1.6809, 0.0, 1.1193, 0.0)
#: Tool pointing straight down (quaternion x, y, z, w).
DOWN = (0.0, 1.0, 0.0, 0.0)
#: Where the tip may go: a box over the table, inside the arm's reach.
WORKSPACE_LOW = np.array([0.2, -0.5, 0.03])
WORKSPACE_HIGH = np.array([0.85, 0.5, 0.75])
TIP_RGBA = (1.0, 0.85, 0.0, 1.0)
_LINK_RADIUS = (0.11, 0.075, 0.075, 0.07, 0.07, 0.065, 0.055, 0.045)


def _cylinder_visual(length: float, radius: float, axis: np.ndarray, material: ET.Element | None):
    visual = ET.Element("visual")
    mid = axis / 2.0
    # URDF cylinders lie along local z; rotate z onto the joint-to-joint direction.
    rpy = "1.5707963 0 0" if abs(axis[1]) > abs(axis[2]) else "0 0 0"
    ET.SubElement(visual, "origin", rpy=rpy, xyz=" ".join(f"{v:.5f}" for v in mid))
    geom = ET.SubElement(visual, "geometry")
    ET.SubElement(geom, "cylinder", length=f"{length:.5f}", radius=f"{radius:.4f}")
    if material is not None:
        visual.append(material)
    return visual


def _next_joint_offsets(root: ET.Element) -> dict[str, np.ndarray]:
    out = {}
    for joint in root.findall("joint"):
        parent = joint.find("parent").get("link")
        xyz = joint.find("origin").get("xyz")
        out[parent] = np.array([float(v) for v in xyz.split()])
    return out


@lru_cache(maxsize=1)
def simplified_urdf() -> str:
    """Path of the primitive-link iiwa URDF, generated once per process into a temp dir."""
    root = ET.parse(os.path.join(data_path(), STOCK_URDF)).getroot()
    offsets = _next_joint_offsets(root)
    for i, link in enumerate(root.findall("link")):
        old = link.find("visual")
        if old is None:
            continue
        material = old.find("material")
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
        axis = offsets.get(link.get("name"), np.array([0.0, 0.0, 0.07]))
        length = float(np.linalg.norm(axis))
        radius = _LINK_RADIUS[min(i, len(_LINK_RADIUS) - 1)]
        link.append(_cylinder_visual(length, radius, axis, material))
    folder = tempfile.mkdtemp(prefix="vpopt-iiwa-")
    path = os.path.join(folder, "iiwa_simplified.urdf")
    ET.ElementTree(root).write(path)
    return path


class Kuka:
    """The arm inside a ``Simulator``: reset to ``HOME``, move the tip by IK, read the tip."""

    def __init__(self, sim: Simulator, visual_detail: str, name: str = "robot") -> None:
        self.sim = sim
        self.name = name
        path = STOCK_URDF if visual_detail == "stock" else simplified_urdf()
        sim.load_urdf(name, path, base_position=(0.0, 0.0, 0.0))
        # The flange is drawn yellow in both detail levels so the tip is easy to see.
        sim.set_link_color(name, TIP_LINK, TIP_RGBA)
        self.reset()
        self.home_tip = self.tip_position()

    def reset(self) -> None:
        self.sim.set_joint_angles(self.name, HOME)

    def tip_position(self) -> np.ndarray:
        return self.sim.link_position(self.name, TIP_LINK)

    def move_tip(self, displacement: np.ndarray) -> None:
        """Ask IK for ``tip + displacement`` (clipped to the workspace) and set the joints."""
        goal = np.clip(self.tip_position() + displacement, WORKSPACE_LOW, WORKSPACE_HIGH)
        q = self.sim.inverse_kinematics(self.name, TIP_LINK, goal, DOWN, rest=HOME)
        self.sim.set_joint_angles(self.name, q)

