"""Fixtures of the export tests: a data directory with one user's finalized signals."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from export_fakes import FakeLibrary  # noqa: E402

from kuri_customizer.store import Store  # noqa: E402

CHOICES: dict[str, dict[str, str | None]] = {
    "idle": {"visual": "visual:3", "auditory": "auditory:2", "kinetic": "kinetic:4"},
    "searching": {"visual": "visual:3", "auditory": None, "kinetic": "kinetic:7"},
    "has_item": {"kinetic": "kinetic:8"},
}


@pytest.fixture
def fake_library() -> FakeLibrary:
    return FakeLibrary()


@pytest.fixture
def home(tmp_path: Path) -> Path:
    """A data directory where user ``alice`` finalized CHOICES."""
    root = tmp_path / "home"
    with Store.open(root) as store:
        for signal, per in CHOICES.items():
            for modality, ref in per.items():
                store.finalize("alice", signal, modality, ref)
    return root


@pytest.fixture
def bundle(home: Path, tmp_path: Path, fake_library: FakeLibrary) -> Path:
    """Alice's exported bundle (a folder)."""
    from kuri_customizer.export.bundle import export_bundle

    return export_bundle(home, "alice", tmp_path / "bundle", library=fake_library)
