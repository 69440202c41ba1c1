"""What a Kuri description is made of (links, joints, visual geometry) and the actuator and
material constants both model writers read (:mod:`.model_gen` builds the description,
:mod:`.model_writers` writes it)."""

from __future__ import annotations

from dataclasses import dataclass, field

from kuri_customizer.robot import meshes

SERVO_KP = (150.0, 150.0, 30.0)
SERVO_KV = (3.0, 3.0, 0.28)
ARMATURE = (0.005, 0.005, 0.0002)
"""Reflected rotor inertia (kg·m²) per joint (MuJoCo; pybullet has no armature)."""

RGBA = {
    "body": (190 / 255, 201 / 255, 203 / 255, 1.0),
    "band": (0.06, 0.06, 0.07, 1.0),
    "panel": (0.50, 0.55, 0.57, 1.0),
    "head": (0.96, 0.96, 0.95, 1.0),
    "inner": (0.02, 0.02, 0.03, 1.0),
    "eyelid": (0.93, 0.93, 0.92, 1.0),
    "screen": (0.03, 0.03, 0.04, 1.0),
    "wheel": (0.12, 0.12, 0.13, 1.0),
    "neck": (0.15, 0.15, 0.16, 1.0),
}


Inertia = tuple[float, float, float, float, float, float]
"""ixx, iyy, izz, ixy, ixz, iyz (kg·m²)."""


@dataclass(frozen=True)
class Geom:
    """One visual shape of a link, in the link's frame."""

    name: str
    """Unique name (MJCF geom name, URDF visual name)."""
    kind: str
    """``box`` (size = full extents), ``sphere`` (radius), ``cylinder`` (radius, length) or ``mesh``."""
    size: tuple[float, ...]
    """Dimensions as ``kind`` says; empty for a mesh."""
    material: str
    """Key of :data:`RGBA`."""
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Origin in the link frame (m)."""
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Roll, pitch, yaw (rad), URDF convention (fixed axes x, y, z)."""
    mesh: str = ""
    """Mesh file name under ``meshes/`` for ``kind == "mesh"``."""


@dataclass(frozen=True)
class Link:
    """A rigid body: its inertia (about the centre of mass, link axes) and its geometry."""

    name: str
    mass: float
    com: tuple[float, float, float]
    inertia: Inertia
    """ixx, iyy, izz, ixy, ixz, iyz (kg·m²) about the centre of mass."""
    geoms: tuple[Geom, ...] = ()
    collision: tuple[Geom, ...] = ()
    """Simple shapes for pybullet's collision model (MuJoCo: contacts are off)."""


@dataclass(frozen=True)
class Joint:
    """A joint between two links; ``origin`` is the child frame in the parent frame."""

    name: str
    kind: str
    """``revolute`` or ``fixed``."""
    parent: str
    child: str
    origin: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    lower: float = 0.0
    upper: float = 0.0
    velocity: float = 0.0
    effort: float = 0.0


@dataclass(frozen=True)
class KuriDescription:
    """The whole model: links, joints (parents before children) and mesh files."""

    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    meshes: dict[str, meshes.Mesh] = field(default_factory=dict)
