"""The catalog: records, versioned builds, resume after a crash, loading and thumbnails."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from kuri_customizer.errors import NotFoundError
from kuri_customizer.library import Library, open_library
from kuri_customizer.library import build as build_mod
from kuri_customizer.library.build import build_builtin
from kuri_customizer.library.builtin.base import BuiltinEntry
from kuri_customizer.library.records import AuditoryData, KineticData
from kuri_customizer.names import BehaviorRef, Modality


class FakeKinetic:
    """A tiny deterministic kinetic source."""

    modality = Modality.KINETIC

    def __init__(self, version: str = "fake-1", n: int = 30) -> None:
        self.version, self.n = version, n

    def entries(self) -> list[BuiltinEntry]:
        words = ["nod", "shake", "look", "blink", "tick"]
        return [
            BuiltinEntry(
                i,
                f"move {i}",
                ("head", words[i % 5]),
                f"Head does {words[i % 5]} {i}.",
                {"id": i},
                2.0,
            )
            for i in range(self.n)
        ]

    def load(self, recipe: dict) -> KineticData:
        t = np.linspace(0, 2, 20)
        a = 0.1 * (recipe["id"] % 7)
        return KineticData(np.stack([a * np.sin(t), 0 * t, 0.1 + 0 * t], 1), rate=9.5, times=t)


class FakeAuditory:
    modality = Modality.AUDITORY
    version = "tone-1"

    def entries(self) -> list[BuiltinEntry]:
        return [
            BuiltinEntry(i, f"tone {i}", ("beep",), "A beep.", {"f": 200 + 50 * i}, 0.5)
            for i in range(6)
        ]

    def load(self, recipe: dict) -> AuditoryData:
        t = np.arange(8000) / 16000
        return AuditoryData(np.sin(2 * np.pi * recipe["f"] * t).astype(np.float32) * 0.5, 16000)


def _lib(tmp_path, *sources) -> Library:
    lib = Library(tmp_path)
    build_builtin(lib, progress=False, workers=1, sources=sources)
    return lib


def test_builtin_counts(library_home) -> None:
    lib = open_library(library_home, build=False)
    stats = lib.stats()
    assert stats["modalities"]["kinetic"] == 2125
    import importlib.util

    if importlib.util.find_spec("kuri_customizer.library.builtin.visual"):
        assert stats["modalities"]["visual"] >= 5912
    if importlib.util.find_spec("kuri_customizer.library.builtin.auditory"):
        assert stats["modalities"]["auditory"] >= 867
    assert all(c["complete"] and c["thumbnails_complete"] for c in lib.collections())


def test_reopen_is_cheap_and_changes_nothing(library_home) -> None:
    import time

    before = open_library(library_home, build=False).version
    t0 = time.perf_counter()
    lib = open_library(library_home, progress=False)
    assert time.perf_counter() - t0 < 5.0  # generous: the benchmark measures < 1 s
    assert lib.version == before


def test_the_study_string_and_the_readable_words_both_find_a_movement(library_home) -> None:
    lib = open_library(library_home, build=False)
    hits = lib.search("nod_tick right_Double Blink_elastic", modality="kinetic", limit=5)
    assert hits[0].ref == BehaviorRef.builtin("kinetic", 1337)
    words = lib.search("ticks right nods blinks twice bouncy", modality="kinetic", limit=5)
    assert BehaviorRef.builtin("kinetic", 1337) in [b.ref for b in words]
    visual = lib.get(lib.refs("visual")[0])
    assert visual.label == visual.name and visual.study_name is None


def test_get_refs_count(library_home) -> None:
    lib = open_library(library_home, build=False)
    b = lib.get("kinetic:1337")
    assert b.name == "nod_tick right_Double Blink_elastic"
    assert b.label == "Ticks step by step to the right and nods · blinks twice · bouncy"
    assert b.study_name == b.name
    assert b.source == "builtin" and b.duration_s == 5.0
    assert lib.get(BehaviorRef.builtin("kinetic", 1337)) == b
    refs = lib.refs("kinetic")
    assert [r.id for r in refs] == list(range(2125))
    assert lib.count("kinetic") == 2125 and lib.count() >= 2125
    with pytest.raises(NotFoundError, match="kinetic:5000"):
        lib.get("kinetic:5000")
    with pytest.raises(NotFoundError):
        lib.get("nosuch/kinetic:1")


def test_load_and_lru(library_home) -> None:
    lib = open_library(library_home, build=False)
    d = lib.load("kinetic:5")
    assert isinstance(d, KineticData) and d.trajectory.shape == (50, 3)
    assert lib.load("kinetic:5") is d


def test_thumbnail_png(library_home) -> None:
    lib = open_library(library_home, build=False)
    for ref in lib.search("", limit=1, modality="kinetic") + lib.search(
        "", limit=1, modality="visual"
    ):
        path = lib.thumbnail(ref.ref)
        with Image.open(path) as im:
            assert im.size == (128, 96) and im.mode == "RGB"


def test_tags_counts(library_home) -> None:
    lib = open_library(library_home, build=False)
    tags = dict(lib.all_tags("kinetic"))
    assert tags["head"] == 2125
    assert tags["blink"] == 850  # Blink + Double Blink: 2 of 5 eyelid patterns
    assert tags["nod"] == 425


def test_version_change_rebuilds_only_that_modality(tmp_path) -> None:
    lib = _lib(tmp_path, FakeKinetic(), FakeAuditory())
    before = {c["modality"]: c for c in lib.collections()}
    v0 = lib.version
    assert lib.count("kinetic") == 30 and lib.count("auditory") == 6
    report = build_builtin(
        lib, progress=False, workers=1, sources=[FakeKinetic("fake-1", 12), FakeAuditory()]
    )
    assert "records" not in report["kinetic"] and "records" not in report["auditory"]
    assert lib.count("kinetic") == 30  # same version: nothing rebuilt
    report = build_builtin(
        lib, progress=False, workers=1, sources=[FakeKinetic("fake-2", 12), FakeAuditory()]
    )
    assert report["kinetic"]["records"] == 12 and "records" not in report["auditory"]
    after = {c["modality"]: c for c in lib.collections()}
    assert after["auditory"] == before["auditory"]
    assert lib.count("kinetic") == 12 and lib.version != v0
    assert len(lib.search("nod", modality="kinetic")) == 3  # FTS index follows the rebuild
    # old thumbnail folder removed, new complete
    folders = list((tmp_path / "cache" / "thumbnails" / "builtin").iterdir())
    assert sorted(f.name for f in folders) == ["auditory-tone-1-t1", "kinetic-fake-2-t1"]
    assert len(list((tmp_path / "cache/thumbnails/builtin/kinetic-fake-2-t1").glob("*.png"))) == 12


def test_build_killed_mid_transaction_keeps_previous_state(tmp_path, monkeypatch) -> None:
    lib = _lib(tmp_path, FakeKinetic())
    real = build_mod.insert_rows

    def crash(conn, rows, tag_rows, modality):
        real(conn, rows[:5], tag_rows[:5], modality)
        raise KeyboardInterrupt  # the process is killed half-way through the inserts

    monkeypatch.setattr(build_mod, "insert_rows", crash)
    with pytest.raises(KeyboardInterrupt):
        build_builtin(lib, progress=False, workers=1, sources=[FakeKinetic("fake-2", 40)])
    monkeypatch.setattr(build_mod, "insert_rows", real)
    assert lib.count("kinetic") == 30 and lib.source_version("builtin", "kinetic") == "fake-1"
    assert len(lib.search("head", limit=100)) == 30
    report = build_builtin(lib, progress=False, workers=1, sources=[FakeKinetic("fake-2", 40)])
    assert report["kinetic"]["records"] == 40 and lib.count("kinetic") == 40


def test_interrupted_thumbnails_resume(tmp_path) -> None:
    lib = _lib(tmp_path, FakeKinetic())
    folder = tmp_path / "cache/thumbnails/builtin/kinetic-fake-1-t1"
    for i in (3, 4, 17):
        (folder / f"{i}.png").unlink()
    with lib.transaction() as conn:
        conn.execute("UPDATE lib_sources SET thumbs_complete=0")
    report = build_builtin(lib, progress=False, workers=1, sources=[FakeKinetic()])
    assert report["kinetic"]["thumbnails"] == 3 and "records" not in report["kinetic"]
    assert len(list(folder.glob("*.png"))) == 30


def test_progress_callback(tmp_path) -> None:
    seen = []
    lib = Library(tmp_path)
    build_builtin(
        lib,
        progress=False,
        workers=1,
        sources=[FakeAuditory()],
        on_progress=lambda s, d, t: seen.append((s, d, t)),
    )
    assert ("auditory records", 6, 6) in seen and ("auditory thumbnails", 6, 6) in seen


def test_auditory_thumbnail_is_a_spectrogram(tmp_path) -> None:
    lib = _lib(tmp_path, FakeAuditory())
    low = np.asarray(Image.open(lib.thumbnail("auditory:0")), dtype=float)
    high = np.asarray(Image.open(lib.thumbnail("auditory:5")), dtype=float)
    # brightest row: a higher tone sits higher in the image (smaller row index)
    assert high.sum(axis=(1, 2)).argmax() < low.sum(axis=(1, 2)).argmax()


def test_concurrent_builds_agree(tmp_path) -> None:
    import threading

    errors = []

    def run() -> None:
        try:
            lib = Library(tmp_path)
            build_builtin(lib, progress=False, workers=1, sources=[FakeKinetic("fake-9", 25)])
            lib.close()
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=run) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    lib = Library(tmp_path)
    assert lib.count("kinetic") == 25 and len(lib.search("head", limit=100)) == 25


def test_older_catalog_layout_is_replaced(tmp_path) -> None:
    import sqlite3

    from kuri_customizer import paths

    conn = sqlite3.connect(str(paths.database_path(tmp_path)))
    conn.executescript(
        "CREATE TABLE lib_meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);"
        "INSERT INTO lib_meta VALUES ('schema_version', '1');"
        "CREATE TABLE lib_behaviors (rowid INTEGER PRIMARY KEY, name TEXT);"
        "CREATE VIRTUAL TABLE lib_fts USING fts5 (name);"
        "CREATE TABLE store_users (id INTEGER PRIMARY KEY, name TEXT);"
        "INSERT INTO store_users VALUES (1, 'alice');"
    )
    conn.close()
    lib = _lib(tmp_path, FakeKinetic())
    assert lib.count("kinetic") == 30 and lib.search("nod", modality="kinetic")
    assert lib.execute("SELECT name FROM store_users") == [("alice",)]  # other layers' tables stay


def test_session_uses_a_temporary_home() -> None:
    import os
    import tempfile

    from kuri_customizer import paths

    home = os.environ["KURI_CUSTOMIZER_HOME"]
    assert home.startswith(tempfile.gettempdir())
    assert paths.data_dir() == paths.data_dir(home)


def test_cleared_thumbnail_cache_is_rebuilt(tmp_path) -> None:
    import shutil

    lib = _lib(tmp_path, FakeKinetic())
    shutil.rmtree(tmp_path / "cache" / "thumbnails")
    report = build_builtin(lib, progress=False, workers=1, sources=[FakeKinetic()])
    assert report["kinetic"]["thumbnails"] == 30
