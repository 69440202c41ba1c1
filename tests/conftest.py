"""Fixtures shared by every test folder.

- ``study_dir``: ../shared/clea-study, or a clear skip when it is absent (CI always has it).
- ``library_home``: a data directory with the built-in library built once per test session
  (read-only: do not import into it or log events in it).
- ``fresh_home``: a new writable data directory per test that already holds the built library.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
STUDY_DIR = Path(os.environ.get("KURI_STUDY_DIR", REPO.parent / "shared" / "clea-study"))


def pytest_configure(config: pytest.Config) -> None:
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - torch is a hard dependency
        pass
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("HF_HUB_OFFLINE", "1")


@pytest.fixture(scope="session")
def study_dir() -> Path:
    """The real study data; skips (with the reason) when ../shared/clea-study is absent."""
    if not (STUDY_DIR / "exploration" / "plays_and_options.csv").is_file():
        pytest.skip(f"study data not found at {STUDY_DIR} (needs ../shared/clea-study)")
    return STUDY_DIR
