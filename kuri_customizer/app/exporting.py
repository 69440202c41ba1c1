"""The page's export: the user's final signals as a bundle (a .zip in ``exports/``)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from kuri_customizer.export.bundle import export_bundle
from kuri_customizer.export.userdata import default_export_path

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import BehaviorReader


def export(data_dir: Path, library: BehaviorReader | None, user: str) -> tuple[str, bytes, Path]:
    """Export ``user``'s final signals as a zipped bundle in ``exports/`` of the data
    directory (:func:`kuri_customizer.export.bundle.export_bundle`); returns (file name,
    content, saved path)."""
    target = default_export_path(data_dir, user, zip=True)
    path = Path(export_bundle(data_dir, user, target, zip=True, library=library))
    return path.name, path.read_bytes(), path
