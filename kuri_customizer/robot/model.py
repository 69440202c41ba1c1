"""The Kuri model files and the few facts about them other layers need.

from kuri_customizer.robot.model import urdf_path, mjcf_path, screen_pose
position, wxyz, size = screen_pose()
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from kuri_customizer import resources
from kuri_customizer.errors import NotFoundError
from kuri_customizer.robot.model_gen import SCREEN_SIZE, screen_frame
from kuri_customizer.robot.model_writers import matrix_to_wxyz


def model_dir() -> Path:
    """``robot_models/kuri``."""
    return resources.robot_models_dir() / "kuri"


def _existing(path: Path) -> Path:
    if not path.is_file():
        raise NotFoundError(
            f"robot model {path}: missing; regenerate it with "
            "`python -m kuri_customizer.robot.model_gen`"
        )
    return path


def urdf_path() -> Path:
    """The URDF (viser/yourdfpy and pybullet)."""
    return _existing(model_dir() / "kuri.urdf")


def mjcf_path() -> Path:
    """The MJCF (MuJoCo), with position actuators on the three head joints."""
    return _existing(model_dir() / "kuri.xml")


class ScreenPose(NamedTuple):
    """Where the chest screen is, in the ``body_link`` frame (z = 0 at the body's bottom,
    0.045 m above the floor; x forward, y to the robot's left)."""

    position: np.ndarray
    """(3,) metres: centre of the image plane, 1 mm in front of the panel's face."""
    wxyz: np.ndarray
    """(4,) rotation body_link ← screen. Screen axes follow viser's ``add_image`` (OpenCV):
    x = image right, y = image down, z = into the body, so an image added with this pose
    faces a viewer in front of the robot the right way round."""
    size: tuple[float, float]
    """Width and height of the panel (m)."""


def screen_pose() -> ScreenPose:
    """The chest screen's pose in ``body_link`` (the ``screen`` link/body of both files)."""
    pos, rot = screen_frame()
    return ScreenPose(pos, matrix_to_wxyz(rot), (float(SCREEN_SIZE[0]), float(SCREEN_SIZE[1])))


BODY_LINK_HEIGHT = 0.045
"""``body_link`` above the floor (m): add it to get floor-frame heights."""
