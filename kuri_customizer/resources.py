"""Files that ship with the project: the robot model and the built-in library's recipes.

In a source checkout (and an editable install) they live at the repository's top level
(``robot_models/``, ``behaviors/``), as the product's layout asks.
"""

from __future__ import annotations

from pathlib import Path

_REPO = Path(__file__).resolve().parent.parent


def robot_models_dir() -> Path:
    """``robot_models/`` (holds ``kuri/kuri.urdf`` and ``kuri/kuri.xml``)."""
    return _REPO / "robot_models"


def behaviors_dir() -> Path:
    """``behaviors/``: recipes of the built-in library and small example asset packs."""
    return _REPO / "behaviors"


def docs_dir() -> Path:
    """``docs/``."""
    return _REPO / "docs"
