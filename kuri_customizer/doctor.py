"""``kuri-customizer doctor``: check ``kuri.sqlite3`` and, when it is damaged, salvage it.

    report = doctor(data_dir)          # report.status: "ok" | "repaired" | "missing"

A damaged database is never written. Its file (and write-ahead log) is copied to a scratch
folder and read from there; every readable row of the users' tables (users, sessions, every
event, page state, file ownership) and of imported collections' catalog rows is copied into a
new database made by the current schema code; rows whose parent was lost are dropped. The
builtin library tables are derived data and are not copied: the next command rebuilds them
(about 2 minutes). Then the damaged files are renamed ``kuri.sqlite3.damaged-<stamp>`` (kept,
never deleted) and the new file takes the database's place.
"""

from __future__ import annotations

import os
import shutil
import sqlite3
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from kuri_customizer import dbhealth, paths
from kuri_customizer.errors import KuriError
from kuri_customizer.library import db as libdb
from kuri_customizer.names import BUILTIN
from kuri_customizer.store.schema import migrate

STORE_TABLES: tuple[str, ...] = (
    "users",
    "sessions",
    "searches",
    "presented_sets",
    "presented_items",
    "tries",
    "query_answers",
    "rankings",
    "ranking_items",
    "finalizations",
    "ui_state",
    "user_files",
)
"""Tables salvaged row by row, parents first."""
_GIVE_UP_AFTER = 4096
"""Consecutive unreadable rowids after which the rest of a table counts as lost."""


@dataclass
class DoctorReport:
    """What ``doctor`` found and did."""

    status: str
    """``ok`` (nothing to do), ``repaired`` (salvaged into a new file) or ``missing``."""
    detail: str = ""
    """The check's finding."""
    salvaged: dict[str, int] = field(default_factory=dict)
    """Rows copied per table."""
    dropped: int = 0
    """Rows dropped because their parent row was lost."""
    unreadable: list[str] = field(default_factory=list)
    """Tables (or ranges) that could not be read in full."""
    kept: list[Path] = field(default_factory=list)
    """The damaged files, renamed and kept."""


def integrity(path: Path) -> str | None:
    """None when ``PRAGMA integrity_check`` passes, else its first findings (one line)."""
    try:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        try:
            rows = conn.execute("PRAGMA integrity_check(5)").fetchall()
        finally:
            conn.close()
    except sqlite3.DatabaseError as exc:
        return " ".join(str(exc).split())
    if rows and rows[0][0] == "ok":
        return None
    return " ".join("; ".join(str(r[0]) for r in rows).split())[:300]


def doctor(data_dir: Path, *, force: bool = False) -> DoctorReport:
    """Check the data directory's database; salvage it into a new file when damaged.

    Args:
        data_dir: the data directory.
        force: salvage even when the check passes (rebuild the file).

    Raises:
        KuriError: when the folder cannot be written (nothing is changed then).
    """
    root = Path(data_dir)
    db = paths.database_path(root)
    if not db.exists():
        return DoctorReport("missing", f"{db}: no database yet (a new one is made on first use)")
    empty = db.stat().st_size == 0
    detail = "the file is empty (0 bytes)" if empty else (integrity(db) or "")
    if not detail and not force:
        return DoctorReport("ok", f"{db}: PRAGMA integrity_check ok")
    report = DoctorReport("repaired", detail or "rebuilt on request (--force)")
    stamp = time.strftime("%Y%m%d-%H%M%S")
    new = root / f".kuri.sqlite3.doctor-{os.getpid()}.tmp"
    with tempfile.TemporaryDirectory(prefix="kuri-doctor-", dir=root) as scratch:
        src_path = Path(scratch) / "damaged.sqlite3"
        for suffix in ("", "-wal"):
            if Path(f"{db}{suffix}").exists():
                shutil.copy2(f"{db}{suffix}", f"{src_path}{suffix}")
        try:
            _salvage(src_path, new, report)
        except BaseException:
            for suffix in ("", "-wal", "-shm"):
                Path(f"{new}{suffix}").unlink(missing_ok=True)
            raise
    for suffix in ("", "-wal", "-shm"):
        old = Path(f"{db}{suffix}")
        if old.exists():
            kept = root / f"kuri.sqlite3.damaged-{stamp}{suffix}"
            os.replace(old, kept)
            report.kept.append(kept)
    os.replace(new, db)
    dbhealth.forget(db)
    return report


def _salvage(src_path: Path, new: Path, report: DoctorReport) -> None:

    dst = sqlite3.connect(new, isolation_level=None)
    try:
        migrate(dst, path=new)
        dst.close()
        dst = libdb.connect(new)  # the catalog's tables (empty: builtin ones rebuild)
        dst.execute("PRAGMA foreign_keys=OFF")
        try:
            src = sqlite3.connect(src_path, isolation_level=None)
        except sqlite3.Error as exc:
            raise KuriError(f"{src_path}: cannot read the damaged database ({exc})") from exc
        try:
            dst.execute("BEGIN IMMEDIATE")
            for table in STORE_TABLES:
                _copy_table(src, dst, table, report)
            _copy_imported_collections(src, dst, report)
            report.dropped = _drop_orphans(dst)
            dst.execute("COMMIT")
        finally:
            src.close()
        check = dst.execute("PRAGMA integrity_check").fetchone()[0]
        if check != "ok":  # pragma: no cover - a fresh file written by SQLite
            raise KuriError(f"{new}: the salvaged database fails its check ({check})")
    finally:
        dst.close()


def _columns(conn: sqlite3.Connection, table: str) -> list[str]:
    try:
        return [str(r[1]) for r in conn.execute(f'PRAGMA table_info("{table}")')]
    except sqlite3.DatabaseError:
        return []


def _rows(
    src: sqlite3.Connection, table: str, cols: list[str], report: DoctorReport, where: str = ""
) -> Iterator[tuple]:
    """Every readable row of ``table`` in rowid order, skipping unreadable stretches."""
    select = ", ".join(f'"{c}"' for c in cols)
    extra = f" AND ({where})" if where else ""
    last = -(2**63)
    misses = 0
    while True:
        try:
            batch = src.execute(
                f'SELECT rowid, {select} FROM "{table}" WHERE rowid > ?{extra} '
                "ORDER BY rowid LIMIT 256",
                (last,),
            ).fetchall()
        except sqlite3.DatabaseError:
            batch = None
        if batch is None:  # a damaged page: probe rowid by rowid past it
            misses += 1
            if misses > _GIVE_UP_AFTER:
                report.unreadable.append(f"{table} after rowid {last}")
                return
            if last == -(2**63):
                last = 0
            last += 1
            try:
                row = src.execute(
                    f'SELECT rowid, {select} FROM "{table}" WHERE rowid = ?{extra}', (last,)
                ).fetchone()
            except sqlite3.DatabaseError:
                continue
            if row is not None:
                misses = 0
                yield tuple(row[1:])
            continue
        if not batch:
            return
        misses = 0
        for row in batch:
            yield tuple(row[1:])
        last = int(batch[-1][0])


def _copy_table(
    src: sqlite3.Connection, dst: sqlite3.Connection, table: str, report: DoctorReport
) -> None:
    have = _columns(src, table)
    if not have:
        if table != "user_files":  # absent before store schema 2
            report.unreadable.append(table)
        return
    cols = [c for c in _columns(dst, table) if c in have]
    marks = ", ".join("?" for _ in cols)
    names = ", ".join(f'"{c}"' for c in cols)
    n = 0
    for row in _rows(src, table, cols, report):
        dst.execute(f'INSERT OR IGNORE INTO "{table}" ({names}) VALUES ({marks})', row)
        n += 1
    report.salvaged[table] = n


def _copy_imported_collections(
    src: sqlite3.Connection, dst: sqlite3.Connection, report: DoctorReport
) -> None:
    """Imported collections' catalog rows (their files are in cache/imported; builtin ones are
    rebuilt). Thumbnails are marked incomplete so they are checked again."""
    cols = [c for c in _columns(dst, "lib_behaviors") if c in _columns(src, "lib_behaviors")]
    if "rowid" not in cols:
        cols = ["rowid", *cols]
    n = 0
    names = ", ".join(f'"{c}"' for c in cols)
    marks = ", ".join("?" for _ in cols)
    where = f"collection != '{BUILTIN}'"
    for row in _rows(src, "lib_behaviors", cols, report, where=where):
        dst.execute(f"INSERT OR IGNORE INTO lib_behaviors ({names}) VALUES ({marks})", row)
        n += 1
    report.salvaged["lib_behaviors (imported)"] = n
    if n:
        for row in _rows(src, "lib_tags", ["tag", "bid", "modality"], report):
            dst.execute("INSERT OR IGNORE INTO lib_tags (tag, bid, modality) VALUES (?, ?, ?)", row)
        src_cols = [c for c in _columns(dst, "lib_sources") if c in _columns(src, "lib_sources")]
        for row in _rows(src, "lib_sources", src_cols, report, where=where):
            rec = dict(zip(src_cols, row, strict=True))
            rec["thumbs_complete"] = 0
            dst.execute(
                f"INSERT OR REPLACE INTO lib_sources ({', '.join(rec)}) "
                f"VALUES ({', '.join('?' for _ in rec)})",
                list(rec.values()),
            )
        dst.execute("DELETE FROM lib_tags WHERE bid NOT IN (SELECT rowid FROM lib_behaviors)")
        dst.execute(  # a collection's count is what survived
            "UPDATE lib_sources SET count = (SELECT COUNT(*) FROM lib_behaviors b WHERE "
            "b.collection = lib_sources.collection AND b.modality = lib_sources.modality)"
        )


def _drop_orphans(dst: sqlite3.Connection) -> int:
    """Delete rows whose parent row was lost (foreign keys), until none is left."""
    dropped = 0
    for _ in range(16):
        bad = dst.execute("PRAGMA foreign_key_check").fetchall()
        if not bad:
            break
        for table, rowid, _parent, _fk in bad:
            if rowid is not None:
                dst.execute(f'DELETE FROM "{table}" WHERE rowid = ?', (rowid,))
                dropped += 1
    return dropped
