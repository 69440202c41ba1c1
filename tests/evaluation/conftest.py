"""Fixtures of the evaluation tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from kuri_customizer.names import Modality


@pytest.fixture(scope="session")
def kinetic_home(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A data dir whose catalog holds the builtin kinetic records only (cheap to build)."""
    from kuri_customizer.library import open_library
    from kuri_customizer.library.build import write_records

    root = tmp_path_factory.mktemp("kinetic_home")
    lib = open_library(root, build=False, progress=False)
    write_records(lib, lib.source(Modality.KINETIC))
    lib.close()
    return root
