"""The simulation backend protocol and the setpoint generator every backend shares.

Semantics of one control period: ``set_targets(q)`` names where the head should be at the end of
the next ``step(dt)``. The backend moves an internal setpoint toward ``q`` at constant velocity
``clip((q − setpoint) / dt, ±JOINT_VELOCITY_LIMIT)`` during that step (so it arrives when the
move is feasible, and lags at the speed limit when it is not) and its joint servos track the
setpoint with velocity feed-forward. After the step the setpoint equals the velocity-limited
reference of :func:`kuri_customizer.robot.trajectory.velocity_limited`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from kuri_customizer.errors import ValidationError
from kuri_customizer.library.records import (
    JOINT_MAX,
    JOINT_MIN,
    JOINT_NEUTRAL,
    JOINT_VELOCITY_LIMIT,
)


@runtime_checkable
class SimBackend(Protocol):
    """A headless physics simulation of Kuri's three head joints [pan, tilt, eyelids]."""

    name: str
    """``mujoco`` or ``pybullet``."""

    def reset(self, q: np.ndarray | None = None) -> None:
        """Put the joints at rest at ``q`` (3,) radians (default: neutral), clipped to range."""
        ...

    def set_targets(self, q: np.ndarray) -> None:
        """Where the joints should be at the end of the next step, (3,) radians."""
        ...

    def step(self, dt: float) -> None:
        """Advance the simulation by ``dt`` seconds (split into equal physics substeps)."""
        ...

    def joint_positions(self) -> np.ndarray:
        """Measured joint positions, (3,) radians."""
        ...

    def joint_velocities(self) -> np.ndarray:
        """Measured joint velocities, (3,) rad/s."""
        ...

    def close(self) -> None:
        """Free the simulator (idempotent)."""
        ...


class RateLimitedBackend:
    """Shared part of the backends: target validation, the setpoint generator, substepping.

    Subclasses implement ``_reset_sim(q)``, ``_command(setpoint, velocity)``, ``_physics_step(h)``,
    ``_read()`` → (positions, velocities) and ``_close()``.
    """

    name = "base"
    max_substep: float = 1.0 / 480.0
    """Longest physics substep (s)."""

    def __init__(self) -> None:
        self._setpoint = JOINT_NEUTRAL.astype(np.float64).copy()
        self._target = self._setpoint.copy()
        self._closed = False

    # -- protocol ------------------------------------------------------------------------
    def reset(self, q: np.ndarray | None = None) -> None:
        """Put the joints at rest at ``q`` (3,) radians (default: neutral), clipped to range."""
        q0 = JOINT_NEUTRAL if q is None else _as_joints(q, "reset q")
        q0 = np.clip(q0, JOINT_MIN, JOINT_MAX).astype(np.float64)
        self._setpoint = q0.copy()
        self._target = q0.copy()
        self._reset_sim(q0)
        self._command(q0, np.zeros(3))

    def set_targets(self, q: np.ndarray) -> None:
        """Where the joints should be at the end of the next step, (3,) radians (clipped)."""
        self._target = np.clip(_as_joints(q, "target"), JOINT_MIN, JOINT_MAX)

    def step(self, dt: float) -> None:
        """Advance by ``dt`` seconds; the setpoint moves toward the target at ≤ the limits."""
        if not (dt > 0 and np.isfinite(dt)):
            raise ValidationError(f"step dt: expected a positive number of seconds, got {dt!r}")
        n = max(1, int(np.ceil(dt / self.max_substep - 1e-9)))
        h = dt / n
        v = np.clip(
            (self._target - self._setpoint) / dt, -JOINT_VELOCITY_LIMIT, JOINT_VELOCITY_LIMIT
        )
        start = self._setpoint
        for i in range(1, n + 1):
            self._command(start + v * (i * h), v)
            self._physics_step(h)
        self._setpoint = np.clip(start + v * dt, JOINT_MIN, JOINT_MAX)

    def joint_positions(self) -> np.ndarray:
        """Measured joint positions, (3,) radians."""
        return self._read()[0]

    def joint_velocities(self) -> np.ndarray:
        """Measured joint velocities, (3,) rad/s."""
        return self._read()[1]

    def setpoint(self) -> np.ndarray:
        """The velocity-limited setpoint the servos track now, (3,) radians."""
        return self._setpoint.copy()

    def close(self) -> None:
        """Free the simulator (idempotent)."""
        if not self._closed:
            self._closed = True
            self._close()

    def __enter__(self) -> RateLimitedBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- for subclasses ------------------------------------------------------------------
    def _reset_sim(self, q: np.ndarray) -> None:
        raise NotImplementedError

    def _command(self, setpoint: np.ndarray, velocity: np.ndarray) -> None:
        raise NotImplementedError

    def _physics_step(self, h: float) -> None:
        raise NotImplementedError

    def _read(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _close(self) -> None:
        pass


def _as_joints(q: object, what: str) -> np.ndarray:
    arr = np.asarray(q, dtype=np.float64).reshape(-1)
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise ValidationError(
            f"{what}: expected 3 finite joint values [pan, tilt, eyelids], got {q!r}"
        )
    return arr
