"""The catalog's SQLite tables (all prefixed ``lib_``) inside the shared ``kuri.sqlite3``.

- ``lib_behaviors``: one row per behavior (collection, modality, id unique).
- ``lib_tags``: (tag, behavior rowid) for AND tag filters and tag counts.
- ``lib_fts``: FTS5 index (porter stemming) over name, tags and description; external content
  kept in sync by triggers.
- ``lib_sources``: one row per (collection, modality): its version, whether its records are
  complete (written in the same transaction as the records) and whether its thumbnails are.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

from kuri_customizer.errors import KuriError

SCHEMA_VERSION = 1

_DDL = """
CREATE TABLE IF NOT EXISTS lib_meta (
    key TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS lib_sources (
    collection TEXT NOT NULL,
    modality TEXT NOT NULL,
    version TEXT NOT NULL,
    complete INTEGER NOT NULL DEFAULT 0,
    thumbs_complete INTEGER NOT NULL DEFAULT 0,
    count INTEGER NOT NULL DEFAULT 0,
    origin TEXT NOT NULL DEFAULT '',
    updated REAL NOT NULL,
    PRIMARY KEY (collection, modality)
);
CREATE TABLE IF NOT EXISTS lib_behaviors (
    rowid INTEGER PRIMARY KEY,
    collection TEXT NOT NULL,
    coll_order INTEGER NOT NULL,
    modality TEXT NOT NULL,
    id INTEGER NOT NULL,
    name TEXT NOT NULL,
    tags TEXT NOT NULL,
    description TEXT NOT NULL,
    source TEXT NOT NULL,
    recipe TEXT NOT NULL,
    duration_s REAL NOT NULL,
    UNIQUE (modality, coll_order, collection, id)
);
CREATE UNIQUE INDEX IF NOT EXISTS lib_behaviors_ref ON lib_behaviors (collection, modality, id);
CREATE TABLE IF NOT EXISTS lib_tags (
    tag TEXT NOT NULL,
    bid INTEGER NOT NULL,
    modality TEXT NOT NULL,
    PRIMARY KEY (tag, bid)
) WITHOUT ROWID;
CREATE INDEX IF NOT EXISTS lib_tags_bid ON lib_tags (bid);
CREATE INDEX IF NOT EXISTS lib_tags_modality ON lib_tags (modality, tag);
CREATE VIRTUAL TABLE IF NOT EXISTS lib_fts USING fts5 (
    name, tags, description,
    content='lib_behaviors', content_rowid='rowid',
    tokenize='porter unicode61 remove_diacritics 2',
    prefix='2 3'
);
CREATE TRIGGER IF NOT EXISTS lib_behaviors_ai AFTER INSERT ON lib_behaviors BEGIN
    INSERT INTO lib_fts (rowid, name, tags, description)
    VALUES (new.rowid, new.name, new.tags, new.description);
END;
CREATE TRIGGER IF NOT EXISTS lib_behaviors_ad AFTER DELETE ON lib_behaviors BEGIN
    INSERT INTO lib_fts (lib_fts, rowid, name, tags, description)
    VALUES ('delete', old.rowid, old.name, old.tags, old.description);
    DELETE FROM lib_tags WHERE bid = old.rowid;
END;
"""


def connect(db_path: Path, *, timeout_s: float = 60.0) -> sqlite3.Connection:
    """Open the database in WAL mode with the catalog's tables (created when missing).

    The connection is in autocommit mode: writers open their own ``BEGIN IMMEDIATE``.

    Raises:
        KuriError: when the file cannot be opened or lacks FTS5 support.
    """
    try:
        conn = sqlite3.connect(
            str(db_path), timeout=timeout_s, isolation_level=None, check_same_thread=False
        )
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA synchronous=NORMAL")
        conn.execute(f"PRAGMA busy_timeout={int(timeout_s * 1000)}")
        has_fts = conn.execute(
            "SELECT 1 FROM sqlite_master WHERE name='lib_fts'"
        ).fetchone()
        if not has_fts or not _schema_current(conn):
            conn.execute("BEGIN IMMEDIATE")
            try:
                for stmt in _statements(_DDL):
                    conn.execute(stmt)
                conn.execute(
                    "INSERT OR REPLACE INTO lib_meta (key, value) VALUES ('schema_version', ?)",
                    (str(SCHEMA_VERSION),),
                )
                conn.execute("COMMIT")
            except BaseException:
                conn.execute("ROLLBACK")
                raise
    except sqlite3.OperationalError as exc:
        if "fts5" in str(exc).lower():
            raise KuriError(f"{db_path}: this Python's SQLite lacks FTS5 support") from exc
        raise KuriError(f"{db_path}: cannot open the library database ({exc})") from exc
    except sqlite3.DatabaseError as exc:
        raise KuriError(f"{db_path}: not a usable SQLite database ({exc})") from exc
    return conn


def _schema_current(conn: sqlite3.Connection) -> bool:
    try:
        row = conn.execute("SELECT value FROM lib_meta WHERE key='schema_version'").fetchone()
    except sqlite3.OperationalError:
        return False
    return bool(row) and row[0] == str(SCHEMA_VERSION)


def _statements(script: str) -> list[str]:
    """Split the DDL into statements (triggers hold ';' inside BEGIN ... END)."""
    out: list[str] = []
    buf: list[str] = []
    for line in script.strip().splitlines():
        buf.append(line)
        text = "\n".join(buf).strip()
        if sqlite3.complete_statement(text):
            out.append(text)
            buf = []
    return out
