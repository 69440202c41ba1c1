"""Fixtures shared by every test folder.

- ``study_dir``: ../shared/clea-study, or a clear skip when it is absent (CI always has it).
- ``library_home``: a data directory with the built-in library built once per test session
  (read-only: do not import into it or log events in it).
- ``fresh_home``: a new writable data directory per test that already holds the built library
  (a copy of the database; the builtin thumbnail cache is shared through a symlink).
- ``pretrained_copier``: ``copy(root) -> Path``, a writable copy of ``library_home`` that also
  holds the default (self-supervised, :mod:`kuri_customizer.learning.features.pretrained`) auditory
  features, produced once per session: the model, the encoder inputs and the embeddings.

The whole session runs with ``KURI_CUSTOMIZER_HOME`` pointing at a temporary directory, so no
test touches the real user data directory.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
STUDY_DIR = Path(os.environ.get("KURI_STUDY_DIR", REPO.parent / "shared" / "clea-study"))
_SESSION_HOME: list[str] = []


def pytest_configure(config: pytest.Config) -> None:
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - torch is a hard dependency
        pass
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    home = tempfile.mkdtemp(prefix="kuri-test-home-")
    _SESSION_HOME.append(home)
    os.environ["KURI_CUSTOMIZER_HOME"] = home


def pytest_unconfigure(config: pytest.Config) -> None:
    for home in _SESSION_HOME:
        shutil.rmtree(home, ignore_errors=True)


@pytest.fixture(scope="session")
def study_dir() -> Path:
    """The real study data; skips (with the reason) when ../shared/clea-study is absent."""
    if not (STUDY_DIR / "exploration" / "plays_and_options.csv").is_file():
        pytest.skip(f"study data not found at {STUDY_DIR} (needs ../shared/clea-study)")
    return STUDY_DIR


@pytest.fixture(scope="session")
def library_home(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A data dir with the whole builtin library (records + thumbnails) built once; read-only."""
    from kuri_customizer.library import open_library

    root = tmp_path_factory.mktemp("library_home")
    lib = open_library(root, build=True, progress=False, workers=2)
    lib.close()
    return root


def copy_home(library_home: Path, root: Path) -> Path:
    """Make ``root`` a writable data dir holding the built library and return it."""
    from kuri_customizer.library import clone_data_dir

    return clone_data_dir(library_home, root)


@pytest.fixture(scope="session")
def home_copier(library_home: Path):
    """``copy(root) -> Path``: a writable copy of ``library_home`` at ``root`` (any scope)."""
    return lambda root: copy_home(library_home, Path(root))


@pytest.fixture
def fresh_home(library_home: Path, tmp_path: Path) -> Path:
    """A new writable data dir holding the built library (db copied, thumbnails shared)."""
    return copy_home(library_home, tmp_path / "home")


@pytest.fixture(scope="session")
def pretrained_home(library_home: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``library_home`` plus the default auditory features, produced once; read-only."""
    from kuri_customizer.learning.features.embeddings import library_embeddings
    from kuri_customizer.library import open_library
    from kuri_customizer.names import Modality

    root = copy_home(library_home, tmp_path_factory.mktemp("pretrained_home") / "home")
    lib = open_library(root, build=False)
    try:
        library_embeddings(root, lib, Modality.AUDITORY)  # inputs + autoencoder + embeddings
    finally:
        lib.close()
    return root


def _link_tree(src: Path, dst: Path) -> None:
    """Hard-link (or copy) every file of ``src`` under ``dst``: the files are only ever replaced
    by an atomic rename, never written in place, so the copies cannot alter the originals."""

    def link(a: str, b: str) -> None:
        try:
            os.link(a, b)
        except OSError:
            shutil.copy2(a, b)

    shutil.copytree(src, dst, copy_function=link, dirs_exist_ok=True)


@pytest.fixture(scope="session")
def pretrained_copier(pretrained_home: Path):
    """``copy(root) -> Path``: a writable copy of ``pretrained_home`` at ``root``."""

    def copy(root: Path | str) -> Path:
        dst = copy_home(pretrained_home, Path(root))
        for sub in ("models", "cache/learning"):
            if (pretrained_home / sub).is_dir():
                _link_tree(pretrained_home / sub, dst / sub)
        return dst

    return copy
