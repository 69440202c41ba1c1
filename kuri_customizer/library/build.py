"""Building the builtin catalog: records per modality, then thumbnails, resumable; and
:func:`open_library`, which opens a data directory's catalog and builds what is stale.

Each builtin modality is written in one transaction that also stores its source's version
with ``complete = 1``; a build killed mid-way leaves the previous state (or nothing), and the
next open rebuilds just that modality. Thumbnails are written file by file (atomic renames)
into a folder named after the version; an interrupted thumbnail pass resumes where it stopped
and ``thumbs_complete`` is set when every file is there.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import shutil
import sqlite3
import sys
import time
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from kuri_customizer import paths
from kuri_customizer.library import thumbnails
from kuri_customizer.library.builtin.sources import SOURCE_CLASSES, make_source
from kuri_customizer.library.catalog import Library, ProgressCallback
from kuri_customizer.library.db import filter_keys
from kuri_customizer.names import BUILTIN, MODALITIES, Modality

CHUNK = 48


def available_sources(lib: Library) -> list[Any]:
    """The library's builtin sources, in modality order."""
    return [lib.source(m) for m in MODALITIES]


def _state(lib: Library, modality: Modality) -> tuple[str | None, bool, bool]:
    rows = lib.execute(
        "SELECT version, complete, thumbs_complete FROM lib_sources WHERE collection=? AND modality=?",
        (BUILTIN, modality.value),
    )
    if not rows:
        return None, False, False
    v, done, tdone = rows[0]
    return v, bool(done), bool(tdone)


def build_builtin(
    lib: Library,
    *,
    progress: bool = True,
    on_progress: ProgressCallback | None = None,
    workers: int = 2,
    force: bool = False,
    thumbs: bool = True,
    sources: Iterable[Any] | None = None,
) -> dict[str, Any]:
    """Bring every builtin modality up to date; returns what was done per modality.

    Args:
        lib: the library to build into.
        progress: show a tqdm bar on stderr.
        on_progress: ``on_progress(stage, done, total)``.
        workers: processes rendering thumbnails (1 = in this process).
        force: rebuild records and thumbnails even when current.
        thumbs: also render missing thumbnails.
        sources: build only these sources (default: every builtin source).
    """
    report: dict[str, Any] = {}
    for source in available_sources(lib) if sources is None else list(sources):
        lib.set_source(source)
        m = source.modality
        version, complete, thumbs_complete = _state(lib, m)
        if version and not thumbnails.builtin_folder(lib.data_dir, m, version).is_dir():
            thumbs_complete = False  # thumbnail style changed or the cache was cleared
        t0 = time.perf_counter()
        did: dict[str, Any] = {"version": source.version}
        if force or not complete or version != source.version:
            n = write_records(lib, source, on_progress=on_progress, force=force)
            did["records"] = n
            thumbs_complete = False
        if thumbs and (force or not thumbs_complete):
            did["thumbnails"] = build_thumbnails(
                lib, source, progress=progress, on_progress=on_progress, workers=workers
            )
        did["seconds"] = round(time.perf_counter() - t0, 3)
        report[m.value] = did
    return report


def write_records(
    lib: Library, source: Any, *, on_progress: ProgressCallback | None = None, force: bool = True
) -> int:
    """Replace the builtin records of ``source.modality`` in one transaction.

    With ``force=False`` nothing is written when the same version is already complete (a
    concurrent build got there first).
    """
    m: Modality = source.modality
    entries = source.entries()
    stage = f"{m.value} records"
    if on_progress:
        on_progress(stage, 0, len(entries))
    rows = []
    tag_rows = []
    for e in entries:
        tags = list(dict.fromkeys(str(t).strip().lower() for t in e.tags if str(t).strip()))
        rows.append(
            (
                BUILTIN,
                0,
                m.value,
                int(e.id),
                e.name,
                json.dumps(tags),
                e.description,
                BUILTIN,
                json.dumps(e.recipe, sort_keys=True),
                float(e.duration_s),
            )
        )
        tag_rows.append(tags)
    with lib.transaction() as conn:
        done = conn.execute(
            "SELECT 1 FROM lib_sources WHERE collection=? AND modality=? AND version=? AND complete=1",
            (BUILTIN, m.value, source.version),
        ).fetchone()
        if done and not force:  # another process finished the same build while we waited
            return len(rows)
        conn.execute(
            "DELETE FROM lib_behaviors WHERE collection=? AND modality=?", (BUILTIN, m.value)
        )
        insert_rows(conn, rows, tag_rows, m.value)
        conn.execute(
            "INSERT OR REPLACE INTO lib_sources "
            "(collection, modality, version, complete, thumbs_complete, count, origin, updated) "
            "VALUES (?, ?, ?, 1, 0, ?, ?, ?)",
            (BUILTIN, m.value, source.version, len(rows), type(source).__module__, time.time()),
        )
    if on_progress:
        on_progress(stage, len(entries), len(entries))
    return len(rows)


def insert_rows(conn: Any, rows: list[tuple], tag_rows: list[list[str]], modality: str) -> None:
    """Insert behavior rows (lib_behaviors column order without rowid) and their tags."""
    sql = (
        "INSERT INTO lib_behaviors (collection, coll_order, modality, id, name, tags, description, "
        "source, recipe, duration_s, keys) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"
    )
    tag_sql = "INSERT OR IGNORE INTO lib_tags (tag, bid, modality) VALUES (?, ?, ?)"
    for row, tags in zip(rows, tag_rows, strict=True):
        cur = conn.execute(sql, (*row, filter_keys(modality, row[0], tags)))
        bid = cur.lastrowid
        conn.executemany(tag_sql, [(t, bid, modality) for t in tags])


def build_thumbnails(
    lib: Library,
    source: Any,
    *,
    progress: bool = True,
    on_progress: ProgressCallback | None = None,
    workers: int = 2,
) -> int:
    """Render the missing thumbnails of ``source``'s modality; returns how many were rendered."""
    from tqdm import tqdm

    m: Modality = source.modality
    version = lib.source_version(BUILTIN, m)
    if version is None:
        return 0
    folder = thumbnails.builtin_folder(lib.data_dir, m, version)
    folder.mkdir(parents=True, exist_ok=True)
    rows = lib.execute(
        "SELECT id, recipe FROM lib_behaviors WHERE collection=? AND modality=? ORDER BY id",
        (BUILTIN, m.value),
    )
    todo = [(int(i), json.loads(r)) for i, r in rows if not (folder / f"{int(i)}.png").is_file()]
    stage = f"{m.value} thumbnails"
    total, done = len(rows), len(rows) - len(todo)
    bar = tqdm(
        total=total, initial=done, desc=stage, unit="thumb", disable=not progress, file=sys.stderr
    )
    if on_progress:
        on_progress(stage, done, total)
    chunks = [todo[i : i + CHUNK] for i in range(0, len(todo), CHUNK)]
    default_cls = SOURCE_CLASSES[m].__name__
    parallel = workers > 1 and len(chunks) > 1 and type(source).__name__ == default_cls
    try:
        if parallel:
            with ProcessPoolExecutor(
                max_workers=workers, mp_context=mp.get_context("spawn")
            ) as pool:
                futures = [pool.submit(_render_chunk, m.value, str(folder), c) for c in chunks]
                for fut in as_completed(futures):
                    n = fut.result()
                    done += n
                    bar.update(n)
                    if on_progress:
                        on_progress(stage, done, total)
        else:
            for c in chunks:
                n = render_entries(source, folder, c)
                done += n
                bar.update(n)
                if on_progress:
                    on_progress(stage, done, total)
    finally:
        bar.close()
    with lib.transaction() as conn:
        conn.execute(
            "UPDATE lib_sources SET thumbs_complete=1 WHERE collection=? AND modality=? AND version=?",
            (BUILTIN, m.value, version),
        )
    _remove_stale(folder)
    return len(todo)


def _remove_stale(folder: Any) -> None:
    """Delete thumbnail folders of older versions of the same modality.

    A shared (symlinked) thumbnail folder, as the tests' ``fresh_home`` uses, is left alone.
    """
    if folder.parent.is_symlink():
        return
    prefix = folder.name.split("-")[0] + "-"
    for other in folder.parent.iterdir():
        if other.is_dir() and other.name.startswith(prefix) and other != folder:
            shutil.rmtree(other, ignore_errors=True)


_WORKER_SOURCES: dict[str, Any] = {}


def _render_chunk(modality: str, folder: str, items: list[tuple[int, dict]]) -> int:
    m = Modality(modality)
    if modality not in _WORKER_SOURCES:
        _WORKER_SOURCES[modality] = make_source(m)
    return render_entries(_WORKER_SOURCES[modality], Path(folder), items)


def render_entries(source: Any, folder: Any, items: Iterable[tuple[int, dict]]) -> int:
    """Render and write thumbnails ``folder/<id>.png`` for ``(id, recipe)`` items."""
    n = 0
    for ident, recipe in items:
        path = folder / f"{ident}.png"
        if path.is_file():
            continue
        data = thumbnails.data_for_thumbnail(source, recipe)
        thumbnails.write_thumbnail(path, source.modality, data)
        n += 1
    return n


def clone_data_dir(src: Path, dst: Path) -> Path:
    """Make ``dst`` a writable data dir holding ``src``'s built library, cheaply.

    The database is copied (SQLite online backup, so ``src`` may be open elsewhere) and the
    builtin thumbnail cache is shared through a symlink. Used by tests and benchmarks that need
    many fresh data directories without rebuilding the library.

    Returns:
        ``dst``.
    """
    dst.mkdir(parents=True, exist_ok=True)
    a = sqlite3.connect(str(paths.database_path(src)))
    b = sqlite3.connect(str(paths.database_path(dst)))
    try:
        a.backup(b)
    finally:
        a.close()
        b.close()
    shared = paths.cache_dir(src) / "thumbnails" / "builtin"
    if shared.is_dir():
        thumbs = paths.cache_dir(dst) / "thumbnails"
        thumbs.mkdir(parents=True, exist_ok=True)
        (thumbs / "builtin").symlink_to(shared, target_is_directory=True)
    return dst


def open_library(
    data_dir: Path | str | None = None,
    *,
    build: bool = True,
    progress: bool = True,
    on_progress: ProgressCallback | None = None,
    workers: int = 2,
) -> Library:
    """Open the catalog of ``data_dir`` (default: the user data dir), building what is stale.

    Args:
        data_dir: the data directory (``paths.data_dir`` resolves the default).
        build: (re)build every builtin modality whose version changed or whose build did not
            complete, and finish missing thumbnails; False opens what is there.
        progress: show a tqdm progress bar on stderr while building.
        on_progress: called as ``on_progress(stage, done, total)`` while building.
        workers: processes rendering thumbnails.
    """
    lib = Library(paths.data_dir(data_dir))
    if build:
        build_builtin(lib, progress=progress, on_progress=on_progress, workers=workers)
    return lib
