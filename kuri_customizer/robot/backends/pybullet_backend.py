"""pybullet backend: ``robot_models/kuri/kuri.urdf``, headless (DIRECT), position control."""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from kuri_customizer.library.records import JOINT_NAMES
from kuri_customizer.robot.backends.base import RateLimitedBackend
from kuri_customizer.robot.model import urdf_path

POSITION_GAIN = 0.6
"""pybullet's ``positionGain`` (its motor is a velocity constraint: unitless, ≤ 1)."""
VELOCITY_GAIN = 1.0
"""pybullet's ``velocityGain``."""


class PybulletBackend(RateLimitedBackend):
    """Kuri's head in pybullet, each joint's motor driven to the setpoint and its velocity."""

    name = "pybullet"

    def __init__(self, *, urdf: Path | None = None, max_substep: float = 1.0 / 240.0) -> None:
        """Start a private DIRECT pybullet instance and load the URDF with a fixed base.

        Args:
            urdf: URDF file (default: the project's Kuri).
            max_substep: Longest physics substep in seconds.
        """
        with _quiet_c_stdout():
            import pybullet
            from pybullet_utils import bullet_client

        super().__init__()
        self._pb = pybullet
        self.max_substep = float(max_substep)
        with _quiet_c_stdout():
            self._client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
            c = self._client
            c.setGravity(0, 0, -9.81)
            self._h = self.max_substep
            c.setTimeStep(self._h)
            self._robot = c.loadURDF(
                str(urdf or urdf_path()),
                useFixedBase=True,
                flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
            )
        by_name = {
            c.getJointInfo(self._robot, i)[1].decode(): i
            for i in range(c.getNumJoints(self._robot))
        }
        missing = [n for n in JOINT_NAMES if n not in by_name]
        if missing:
            raise ValueError(f"{urdf}: joints {missing} not found")
        self._idx = [by_name[n] for n in JOINT_NAMES]
        self._effort = [c.getJointInfo(self._robot, i)[10] for i in self._idx]
        for i in self._idx:
            c.changeDynamics(
                self._robot, i, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0
            )
        self.reset()

    def _reset_sim(self, q: np.ndarray) -> None:
        for i, v in zip(self._idx, q, strict=True):
            self._client.resetJointState(self._robot, i, float(v), 0.0)

    def _command(self, setpoint: np.ndarray, velocity: np.ndarray) -> None:
        self._client.setJointMotorControlArray(
            self._robot,
            self._idx,
            self._pb.POSITION_CONTROL,
            targetPositions=setpoint.tolist(),
            targetVelocities=velocity.tolist(),
            positionGains=[POSITION_GAIN] * 3,
            velocityGains=[VELOCITY_GAIN] * 3,
            forces=self._effort,
        )

    def _physics_step(self, h: float) -> None:
        if h != self._h:
            self._h = h
            self._client.setTimeStep(h)
        self._client.stepSimulation()

    def _read(self) -> tuple[np.ndarray, np.ndarray]:
        states = self._client.getJointStates(self._robot, self._idx)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def _close(self) -> None:
        with contextlib.suppress(Exception):  # already gone
            self._client.disconnect()


@contextlib.contextmanager
def _quiet_c_stdout() -> Iterator[None]:
    """Silence what the pybullet C library prints on import/connect/load (fds 1 and 2)."""
    fds = []
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
            fds.append(stream.fileno())
        except (AttributeError, OSError, ValueError):  # captured stream without a descriptor
            pass
    saved = [os.dup(fd) for fd in fds]
    try:
        with open(os.devnull, "wb") as null:
            for fd in fds:
                os.dup2(null.fileno(), fd)
            try:
                yield
            finally:
                _flush_c_stdio()
                for fd, old in zip(fds, saved, strict=True):
                    os.dup2(old, fd)
    finally:
        for old in saved:
            os.close(old)


def _flush_c_stdio() -> None:
    """Flush the C library's stdout buffer (pybullet prints with printf)."""

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).fflush(None)
