"""The one PyBullet wrapper: only this module imports pybullet.

Modelled on panda-gym's ``pybullet.py``: one ``BulletClient`` per ``Simulator`` (so several
scenes live side by side in one process, as the controller's population needs), bodies
addressed by name (ids never leave this module), and rendering toggles as context managers
whose ``finally`` restores the state.

The scene is kinematic: joints are set with ``resetJointState`` from an IK solution, never
integrated by ``stepSimulation``. That keeps every frame deterministic and cheap (~0.1 ms for
IK plus reset) and the reward depends only on where the arm is, as in the paper.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import numpy as np


def _libc_fflush() -> None:
    import ctypes

    # without a libc symbol table the banner just shows
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).fflush(None)


@contextmanager
def _quiet_c_stdout(*streams: object) -> Iterator[None]:
    """Send C-level writes to ``streams``' fds (default: stdout) to /dev/null: pybullet's C
    code prints its build banner on stderr on import and ``argv[0]=`` on stdout on every
    connect, hundreds of lines over a study's progress bar. The Python streams are
    flushed first and their fds restored in ``finally``."""
    fds = []
    for stream in streams or (sys.stdout,):
        try:
            fds.append(stream.fileno())  # type: ignore[attr-defined]
        except (AttributeError, OSError, ValueError):  # no real fd (e.g. captured): skip
            continue
        stream.flush()  # type: ignore[attr-defined]
    saved = [os.dup(fd) for fd in fds]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(devnull, fd)
        yield
    finally:
        _libc_fflush()  # C stdio buffers what it printed; flush it while the fds are null
        for fd, old in zip(fds, saved, strict=True):
            os.dup2(old, fd)
            os.close(old)
        os.close(devnull)


with _quiet_c_stdout(sys.stdout, sys.stderr):  # the build banner goes to stderr
    import pybullet
import pybullet_data  # noqa: E402
from pybullet_utils.bullet_client import BulletClient  # noqa: E402


def data_path() -> str:
    """Folder of the URDFs shipped by ``pybullet_data``."""
    return pybullet_data.getDataPath()


class Simulator:
    """A DIRECT-mode PyBullet client holding named bodies. Not thread-safe; cheap to create."""

    def __init__(self) -> None:
        with _quiet_c_stdout():
            self._client = BulletClient(connection_mode=pybullet.DIRECT)
        self._client.setAdditionalSearchPath(data_path())
        self._bodies: dict[str, int] = {}
        self._limits: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._closed = False

    # --- lifecycle -------------------------------------------------------------------
    def close(self) -> None:
        if not self._closed:
            self._client.disconnect()
            self._closed = True

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextmanager
    def no_rendering(self) -> Iterator[None]:
        """Disable the debug visualiser while building bodies (a no-op cost in DIRECT mode)."""
        self._client.configureDebugVisualizer(self._client.COV_ENABLE_RENDERING, 0)
        try:
            yield
        finally:
            self._client.configureDebugVisualizer(self._client.COV_ENABLE_RENDERING, 1)

    # --- bodies ----------------------------------------------------------------------
    def _add(self, name: str, body: int) -> None:
        if name in self._bodies:
            raise ValueError(f"a body named {name!r} already exists")
        self._bodies[name] = body

    def load_urdf(self, name: str, path: str, base_position: Sequence[float]) -> None:
        body = self._client.loadURDF(path, basePosition=list(base_position), useFixedBase=True)
        self._add(name, body)

    def create_box(self, name: str, half_extents: Sequence[float], position: Sequence[float],
                   rgba: Sequence[float]) -> None:
        """A visual-only box (no collision shape: the scene is kinematic)."""
        visual = self._client.createVisualShape(
            self._client.GEOM_BOX, halfExtents=list(half_extents), rgbaColor=list(rgba)
        )
        body = self._client.createMultiBody(baseMass=0.0, baseVisualShapeIndex=visual,
                                            basePosition=list(position))
        self._add(name, body)

    def create_sphere(self, name: str, radius: float, position: Sequence[float],
                      rgba: Sequence[float]) -> None:
        visual = self._client.createVisualShape(
            self._client.GEOM_SPHERE, radius=radius, rgbaColor=list(rgba)
        )
        body = self._client.createMultiBody(baseMass=0.0, baseVisualShapeIndex=visual,
                                            basePosition=list(position))
        self._add(name, body)

    def set_base_position(self, name: str, position: Sequence[float]) -> None:
        self._client.resetBasePositionAndOrientation(self._bodies[name], list(position),
                                                     [0.0, 0.0, 0.0, 1.0])

    def body_position(self, name: str) -> np.ndarray:
        return np.array(self._client.getBasePositionAndOrientation(self._bodies[name])[0])

    def set_link_color(self, name: str, link: int, rgba: Sequence[float]) -> None:
        self._client.changeVisualShape(self._bodies[name], link, rgbaColor=list(rgba))

    # --- joints and links ------------------------------------------------------------
    def n_joints(self, name: str) -> int:
        return self._client.getNumJoints(self._bodies[name])

    def joint_limits(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper joint limits, read once per body (IK asks for them every frame)."""
        if name not in self._limits:
            body = self._bodies[name]
            info = [self._client.getJointInfo(body, j) for j in range(self.n_joints(name))]
            self._limits[name] = (np.array([i[8] for i in info]), np.array([i[9] for i in info]))
        return self._limits[name]

    def set_joint_angles(self, name: str, angles: Sequence[float]) -> None:
        body = self._bodies[name]
        for j, q in enumerate(angles):
            self._client.resetJointState(body, j, float(q))

    def joint_angles(self, name: str) -> np.ndarray:
        body = self._bodies[name]
        states = self._client.getJointStates(body, list(range(self.n_joints(name))))
        return np.array([s[0] for s in states])

    def link_position(self, name: str, link: int) -> np.ndarray:
        """World position of a link's URDF frame, computed by forward kinematics."""
        state = self._client.getLinkState(self._bodies[name], link, computeForwardKinematics=True)
        return np.array(state[4])

    def inverse_kinematics(self, name: str, link: int, position: Sequence[float],
                           orientation: Sequence[float], rest: Sequence[float],
                           iterations: int = 40) -> np.ndarray:
        """Joint angles putting ``link`` at ``position`` with ``orientation`` (null-space IK)."""
        lower, upper = self.joint_limits(name)
        q = self._client.calculateInverseKinematics(
            self._bodies[name], link, list(position), list(orientation),
            lowerLimits=list(lower), upperLimits=list(upper),
            jointRanges=list(upper - lower), restPoses=list(rest),
            maxNumIterations=iterations, residualThreshold=1e-5,
        )
        return np.array(q)

    # --- camera ----------------------------------------------------------------------
    def render(self, eye: Sequence[float], target: Sequence[float], up: Sequence[float],
               fov: float, size: int, near: float = 0.05, far: float = 6.0) -> np.ndarray:
        """RGB image, uint8, shape ``(3, size, size)``, from PyBullet's software renderer."""
        view = self._client.computeViewMatrix(list(eye), list(target), list(up))
        proj = self._client.computeProjectionMatrixFOV(fov, 1.0, near, far)
        _, _, rgba, _, _ = self._client.getCameraImage(
            size, size, view, proj, shadow=0,
            renderer=self._client.ER_TINY_RENDERER,
            flags=self._client.ER_NO_SEGMENTATION_MASK,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(size, size, 4)[:, :, :3]
        return np.ascontiguousarray(rgb.transpose(2, 0, 1))
