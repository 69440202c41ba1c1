"""The page's export: the user's final signals as a bundle (or a JSON of the choices)."""

from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from kuri_customizer import paths
from kuri_customizer.names import MODALITIES, SIGNALS, BehaviorRef, Modality, Signal

if TYPE_CHECKING:
    from kuri_customizer.library.protocols import BehaviorReader


def export(
    data_dir: Path,
    library: BehaviorReader | None,
    user: str,
    finals: dict[Signal, dict[Modality, BehaviorRef | None]],
) -> tuple[str, bytes, Path]:
    """Export ``user``'s final signals; returns (file name, content, saved path).

    Uses ``kuri_customizer.export.bundle.export_bundle`` when it exists, else writes a JSON
    of the choices (``finals``) to ``exports/`` in the data directory.
    """
    out_dir = data_dir / "exports"
    stamp = time.strftime("%Y%m%d-%H%M%S")
    export_bundle: Any = None
    with contextlib.suppress(ImportError):
        from kuri_customizer.export.bundle import export_bundle
    if export_bundle is not None:
        from kuri_customizer.export.userdata import default_export_path

        target = default_export_path(data_dir, user, zip=True)
        result = export_bundle(data_dir, user, target, zip=True, library=library)
        path = Path(result) if result is not None else target
        if path.is_file():
            return path.name, path.read_bytes(), path
    doc = {
        "user": user,
        "exported": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "signals": {
            s.value: {
                m.value: (str(finals[s][m]) if finals[s][m] is not None else None)
                for m in MODALITIES
                if m in finals.get(s, {})
            }
            for s in SIGNALS
        },
    }
    path = out_dir / f"kuri-signals-{user}-{stamp}.json"
    text = json.dumps(doc, indent=2) + "\n"
    paths.atomic_write_text(path, text)
    return path.name, text.encode("utf-8"), path
