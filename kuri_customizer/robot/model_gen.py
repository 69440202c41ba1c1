"""Generate ``robot_models/kuri/`` (URDF, MJCF and meshes) from one Python description.

    .venv/bin/python -m kuri_customizer.robot.model_gen            # rewrite robot_models/kuri
    .venv/bin/python -m kuri_customizer.robot.model_gen --check    # exit 1 if the files are stale

The description (:func:`kuri_description`) is the single source of truth: links with their
inertia and visual geometry, and the three head joints with the working ranges and velocity
limits of ``kuri_customizer.library.records``; docs/robot.md ("The model") lists its numbers.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

from kuri_customizer import paths, resources
from kuri_customizer.library.records import (
    JOINT_MAX,
    JOINT_MIN,
    JOINT_NAMES,
    JOINT_VELOCITY_LIMIT,
)
from kuri_customizer.robot import meshes
from kuri_customizer.robot.model_spec import Geom, Inertia, Joint, KuriDescription, Link
from kuri_customizer.robot.model_writers import mjcf_text, urdf_text

BASE_HEIGHT = 0.045
"""base_link above the floor (m)."""
HEAD_ORIGIN_Z = 0.360
"""Pan/tilt/eyelid origin above body_link (m): head centre 0.405 m above the floor."""
HEAD_RADIUS = 0.117
INNER_RADIUS = 0.115
EYELID_RADIUS = 0.116
EYE_AZIMUTH = np.deg2rad(20.0)
EYE_DIAMETER = 0.036
EYELID_EDGE_ELEVATION = 0.166
"""Elevation (rad) of the eyelid cap's lower edge when the lids are open (joint at 0)."""
BAND_TOP = 0.081
SCREEN_CENTER_Z = 0.215 - BASE_HEIGHT
"""Chest screen centre above body_link (m)."""
SCREEN_SIZE = (0.09, 0.09)
SCREEN_TILT = np.deg2rad(13.0)
SCREEN_DEPTH = 0.015
EFFORT = (6.0, 6.0, 1.0)
"""N·m per joint: enough for the servo, well above what the head needs."""


def _box_inertia(m: float, a: float, b: float, c: float) -> Inertia:
    return (m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12, 0, 0, 0)


def _cyl_inertia(m: float, r: float, h: float) -> Inertia:
    side = m * (3 * r * r + h * h) / 12
    return (side, side, m * r * r / 2, 0, 0, 0)


def screen_frame() -> tuple[np.ndarray, np.ndarray]:
    """The screen's frame in body_link: position (3,) and rotation matrix (3, 3).

    Axes follow viser's image convention (OpenCV): x = image right (the robot's left, +y),
    y = image down along the tilted panel, z = into the body; a viewer in front sees the image
    the right way round. The origin is 1 mm in front of the panel's face.
    """
    z = SCREEN_CENTER_Z
    normal = np.array([np.cos(SCREEN_TILT), 0.0, np.sin(SCREEN_TILT)])  # outward, tilted back
    down = np.array([np.sin(SCREEN_TILT), 0.0, -np.cos(SCREEN_TILT)])
    rot = np.column_stack([[0.0, 1.0, 0.0], down, -normal])
    face_x = float(meshes.body_radius(z)) + 0.004
    pos = np.array([face_x, 0.0, z]) + 0.001 * normal
    return pos, rot


def _rpy_from_matrix(r: np.ndarray) -> tuple[float, float, float]:
    pitch = float(np.arcsin(-np.clip(r[2, 0], -1, 1)))
    roll = float(np.arctan2(r[2, 1], r[2, 2]))
    yaw = float(np.arctan2(r[1, 0], r[0, 0]))
    return roll, pitch, yaw


def kuri_description() -> KuriDescription:
    """Build the model description (deterministic; a few tens of milliseconds)."""
    mesh_files: dict[str, meshes.Mesh] = {
        "band.obj": meshes.lathe(0.0, BAND_TOP, n_z=10, n_theta=72, cap_lo=True, cap_hi=False),
        "body.obj": meshes.lathe(BAND_TOP, 0.32, n_z=36, n_theta=72, cap_lo=False, cap_hi=True),
        "panel_left.obj": meshes.side_panel(
            1.0, z_lo=0.11, z_hi=0.24, half_width=0.055, offset=0.0012
        ),
        "panel_right.obj": meshes.side_panel(
            -1.0, z_lo=0.11, z_hi=0.24, half_width=0.055, offset=0.0012
        ),
        "head.obj": meshes.sphere_with_holes(
            HEAD_RADIUS,
            meshes.eye_directions(EYE_AZIMUTH),
            EYE_DIAMETER / 2,
            n_lat=64,
            n_lon=128,
        ),
        "eyelid.obj": meshes.spherical_patch(
            EYELID_RADIUS, el_lo=EYELID_EDGE_ELEVATION, el_hi=1.35, az_half=1.0, n_el=24, n_az=32
        ),
    }
    eyelid_mass = 0.04
    lid_com, lid_inertia = meshes.shell_mass_properties(mesh_files["eyelid.obj"], eyelid_mass)
    head_mass, inner_mass = 0.55, 0.35
    i_head = 2 / 3 * head_mass * HEAD_RADIUS**2 + 2 / 5 * inner_mass * INNER_RADIUS**2
    s_pos, s_rot = screen_frame()
    links = (
        Link("base_footprint", 0.001, (0, 0, 0), (1e-6, 1e-6, 1e-6, 0, 0, 0)),
        Link(
            "base_link",
            2.0,
            (0, 0, 0),
            _box_inertia(2.0, 0.25, 0.25, 0.08),
            geoms=(
                Geom(
                    "wheel_left",
                    "cylinder",
                    (0.045, 0.03),
                    "wheel",
                    (0, 0.0875, 0),
                    (np.pi / 2, 0, 0),
                ),
                Geom(
                    "wheel_right",
                    "cylinder",
                    (0.045, 0.03),
                    "wheel",
                    (0, -0.0875, 0),
                    (np.pi / 2, 0, 0),
                ),
                Geom("caster_front", "sphere", (0.02,), "wheel", (0.1, 0, -0.025)),
                Geom("caster_back", "sphere", (0.02,), "wheel", (-0.1, 0, -0.025)),
            ),
        ),
        Link(
            "body_link",
            4.0,
            (0, 0, 0.14),
            _cyl_inertia(4.0, 0.14, 0.32),
            geoms=(
                Geom("band", "mesh", (), "band", mesh="band.obj"),
                Geom("body", "mesh", (), "body", mesh="body.obj"),
                Geom("panel_left", "mesh", (), "panel", mesh="panel_left.obj"),
                Geom("panel_right", "mesh", (), "panel", mesh="panel_right.obj"),
            ),
            collision=(Geom("body_collision", "cylinder", (0.15, 0.32), "body", (0, 0, 0.16)),),
        ),
        Link(
            "screen",
            0.05,
            (0, 0, SCREEN_DEPTH / 2 + 0.001),
            _box_inertia(0.05, SCREEN_SIZE[0], SCREEN_SIZE[1], SCREEN_DEPTH),
            geoms=(
                Geom(
                    "screen_panel",
                    "box",
                    (SCREEN_SIZE[0], SCREEN_SIZE[1], SCREEN_DEPTH),
                    "screen",
                    (0, 0, SCREEN_DEPTH / 2 + 0.001),
                ),
            ),
        ),
        Link(
            "head_1_link",
            0.25,
            (0, 0, -0.06),
            _cyl_inertia(0.25, 0.08, 0.03),
            geoms=(Geom("neck", "cylinder", (0.085, 0.02), "neck", (0, 0, -0.075)),),
        ),
        Link(
            "head_2_link",
            head_mass + inner_mass,
            (0, 0, 0),
            (i_head, i_head, i_head, 0, 0, 0),
            geoms=(
                Geom("head", "mesh", (), "head", mesh="head.obj"),
                Geom("head_inner", "sphere", (INNER_RADIUS,), "inner"),
            ),
            collision=(Geom("head_collision", "sphere", (HEAD_RADIUS,), "head"),),
        ),
        Link(
            "eyelids_link",
            eyelid_mass,
            tuple(float(x) for x in lid_com),  # type: ignore[arg-type]
            (
                float(lid_inertia[0, 0]),
                float(lid_inertia[1, 1]),
                float(lid_inertia[2, 2]),
                float(lid_inertia[0, 1]),
                float(lid_inertia[0, 2]),
                float(lid_inertia[1, 2]),
            ),
            geoms=(Geom("eyelid", "mesh", (), "eyelid", mesh="eyelid.obj"),),
        ),
    )
    pan, tilt, lids = JOINT_NAMES
    joints = (
        Joint("base_joint", "fixed", "base_footprint", "base_link", (0, 0, BASE_HEIGHT)),
        Joint("body_joint", "fixed", "base_link", "body_link", (0, 0, 0)),
        Joint(
            "screen_joint",
            "fixed",
            "body_link",
            "screen",
            tuple(float(x) for x in s_pos),  # type: ignore[arg-type]
            _rpy_from_matrix(s_rot),
        ),
        *(
            Joint(
                name,
                "revolute",
                parent,
                child,
                origin,
                axis=axis,
                lower=float(JOINT_MIN[i]),
                upper=float(JOINT_MAX[i]),
                velocity=float(JOINT_VELOCITY_LIMIT[i]),
                effort=EFFORT[i],
            )
            for i, (name, parent, child, origin, axis) in enumerate(
                (
                    (pan, "body_link", "head_1_link", (0.0, 0.0, HEAD_ORIGIN_Z), (0.0, 0.0, 1.0)),
                    (tilt, "head_1_link", "head_2_link", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
                    (lids, "head_2_link", "eyelids_link", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
                )
            )
        ),
    )
    return KuriDescription(links=links, joints=joints, meshes=mesh_files)


def generated_files(desc: KuriDescription | None = None) -> dict[str, str]:
    """Every file of ``robot_models/kuri/`` as text, keyed by relative path."""
    desc = desc or kuri_description()
    files = {"kuri.urdf": urdf_text(desc), "kuri.xml": mjcf_text(desc)}
    for name, mesh in desc.meshes.items():
        files[f"meshes/{name}"] = meshes.obj_text(mesh, comment=f"kuri-customizer Kuri: {name}")
    return files


def write_model(out_dir: Path | None = None) -> list[Path]:
    """Write the generated files (atomically) into ``out_dir`` (default robot_models/kuri)."""
    out_dir = out_dir or resources.robot_models_dir() / "kuri"
    written = []
    for rel, text in generated_files().items():
        path = out_dir / rel
        paths.atomic_write_text(path, text)
        written.append(path)
    return written


def stale_files(out_dir: Path | None = None, *, atol: float = 0.0) -> list[str]:
    """Relative paths whose content differs from what the description generates.

    Args:
        out_dir: The model folder (default robot_models/kuri).
        atol: Accept numbers that differ by at most this much (last-digit rounding on another
            platform); 0 demands identical text.
    """
    out_dir = out_dir or resources.robot_models_dir() / "kuri"
    stale = []
    for rel, text in generated_files().items():
        path = out_dir / rel
        if not path.is_file():
            stale.append(rel)
            continue
        have = path.read_text(encoding="utf-8")
        if have != text and not (atol > 0 and _same_within(have, text, atol)):
            stale.append(rel)
    return stale


def _same_within(a: str, b: str, atol: float) -> bool:

    split = re.compile(r"(-?\d+(?:\.\d+)?(?:e[-+]?\d+)?)")
    ta, tb = split.split(a), split.split(b)
    if len(ta) != len(tb):
        return False
    for i, (x, y) in enumerate(zip(ta, tb, strict=True)):
        if i % 2 == 0:
            if x != y:
                return False
        elif abs(float(x) - float(y)) > atol:
            return False
    return True


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: regenerate the model, or check that it is up to date."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only report stale files")
    parser.add_argument("--out", type=Path, default=None, help="output folder")
    args = parser.parse_args(argv)
    if args.check:
        stale = stale_files(args.out)
        for rel in stale:
            print(f"stale: {rel}")
        return 1 if stale else 0
    for path in write_model(args.out):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
