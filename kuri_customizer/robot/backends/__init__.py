"""Simulation backends: ``make_backend("mujoco")`` (default) or ``make_backend("pybullet")``.

from kuri_customizer.robot.backends import make_backend
backend = make_backend("mujoco")
backend.reset(); backend.set_targets([0.3, 0.0, 0.1]); backend.step(1 / 30)
backend.joint_positions()  # (3,) radians
"""

from __future__ import annotations

from kuri_customizer.errors import ValidationError
from kuri_customizer.robot.backends.base import RateLimitedBackend, SimBackend
from kuri_customizer.robot.backends.mujoco_backend import MujocoBackend
from kuri_customizer.robot.backends.pybullet_backend import PybulletBackend

BACKENDS: tuple[str, ...] = ("mujoco", "pybullet")


def make_backend(name: str = "mujoco", **options: object) -> RateLimitedBackend:
    """A new headless backend by name (``mujoco`` or ``pybullet``).

    Raises:
        ValidationError: for an unknown name.
    """
    key = str(name).strip().lower()
    if key == "mujoco":
        return MujocoBackend(**options)  # type: ignore[arg-type]
    if key == "pybullet":
        return PybulletBackend(**options)  # type: ignore[arg-type]
    raise ValidationError(f"backend: unknown {name!r}; expected one of {', '.join(BACKENDS)}")


__all__ = ["BACKENDS", "SimBackend", "RateLimitedBackend", "make_backend"]
