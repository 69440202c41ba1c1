"""The catalog's SQLite tables (all prefixed ``lib_``) inside the shared ``kuri.sqlite3``.

- ``lib_behaviors``: one row per behavior (collection, modality, id unique).
- ``lib_tags``: (tag, behavior rowid) for AND tag filters and tag counts.
- ``lib_fts``: FTS5 index (porter stemming) over name, tags and description, plus ``keys``:
  one opaque token per modality, collection and tag (:func:`filter_keys`), so filters are
  posting-list intersections inside FTS5 and ``ORDER BY rank LIMIT n`` needs no join; external
  content kept in sync by triggers.
- ``lib_sources``: one row per (collection, modality): its version, whether its records are
  complete (written in the same transaction as the records) and whether its thumbnails are.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

from kuri_customizer import dbhealth
from kuri_customizer.errors import KuriError

SCHEMA_VERSION = 2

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
    keys TEXT NOT NULL,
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
    name, tags, description, keys,
    content='lib_behaviors', content_rowid='rowid',
    tokenize='porter unicode61 remove_diacritics 2',
    prefix='2 3'
);
CREATE TRIGGER IF NOT EXISTS lib_behaviors_ai AFTER INSERT ON lib_behaviors BEGIN
    INSERT INTO lib_fts (rowid, name, tags, description, keys)
    VALUES (new.rowid, new.name, new.tags, new.description, new.keys);
END;
CREATE TRIGGER IF NOT EXISTS lib_behaviors_ad AFTER DELETE ON lib_behaviors BEGIN
    INSERT INTO lib_fts (lib_fts, rowid, name, tags, description, keys)
    VALUES ('delete', old.rowid, old.name, old.tags, old.description, old.keys);
    DELETE FROM lib_tags WHERE bid = old.rowid;
END;
"""


def connect(db_path: Path, *, timeout_s: float = 20.0) -> sqlite3.Connection:
    """Open the database in WAL mode with the catalog's tables (created when missing).

    The connection is in autocommit mode: writers open their own ``BEGIN IMMEDIATE``.

    Raises:
        KuriError: when the file cannot be opened or lacks FTS5 support, is damaged or is
            empty in a data directory used before (``dbhealth.check_database``).
    """
    dbhealth.check_database(Path(db_path))
    try:
        conn = sqlite3.connect(
            str(db_path), timeout=timeout_s, isolation_level=None, check_same_thread=False
        )
        dbhealth.enable_wal(conn, path=db_path)
        conn.execute("PRAGMA synchronous=NORMAL")
        conn.execute(f"PRAGMA busy_timeout={int(timeout_s * 1000)}")
        has_fts = conn.execute("SELECT 1 FROM sqlite_master WHERE name='lib_fts'").fetchone()
        if not has_fts or not _schema_current(conn):
            dbhealth.begin_immediate(conn, path=db_path)
            try:
                if has_fts:  # an older catalog layout: drop it, builtin modalities rebuild
                    _drop_all(conn)
                for stmt in _statements(_DDL):
                    conn.execute(stmt)
                conn.execute(
                    "INSERT INTO lib_fts (lib_fts, rank) VALUES ('rank', ?)", (RANK_FUNCTION,)
                )
                conn.execute(
                    "INSERT OR REPLACE INTO lib_meta (key, value) VALUES ('schema_version', ?)",
                    (str(SCHEMA_VERSION),),
                )
                conn.execute("COMMIT")
            except BaseException:
                conn.execute("ROLLBACK")
                raise
    except sqlite3.OperationalError as exc:
        if dbhealth.is_busy(exc) or dbhealth.is_damage(exc):
            raise dbhealth.as_kuri_error(exc, db_path) from exc
        if "fts5" in str(exc).lower():
            raise KuriError(f"{db_path}: this Python's SQLite lacks FTS5 support") from exc
        raise KuriError(f"{db_path}: cannot open the library database ({exc})") from exc
    except sqlite3.DatabaseError as exc:
        if dbhealth.is_damage(exc) and "not a database" not in str(exc):
            raise dbhealth.as_kuri_error(exc, db_path) from exc
        raise KuriError(f"{db_path}: not a usable SQLite database ({exc})") from exc
    return conn


RANK_FUNCTION = "bm25(8.0, 4.0, 1.0, 0.0)"
"""Weights of name, tags, description; the filter keys do not count."""


def _hex_token(prefix: str, text: str) -> str:
    # Letters+digits only (one unicode61 token); the trailing digit keeps the Porter stemmer off.
    return f"{prefix}{text.encode('utf-8').hex()}0"


def modality_key(modality: str) -> str:
    """FTS token standing for ``modality``."""
    return _hex_token("m", modality)


def collection_key(collection: str) -> str:
    """FTS token standing for ``collection``."""
    return _hex_token("c", collection)


def tag_key(tag: str) -> str:
    """FTS token standing for exactly the tag ``tag``."""
    return _hex_token("t", tag)


def filter_keys(modality: str, collection: str, tags: list[str]) -> str:
    """The ``keys`` column of a behavior: its modality, collection and tag tokens."""
    return " ".join([modality_key(modality), collection_key(collection), *map(tag_key, tags)])


def _drop_all(conn: sqlite3.Connection) -> None:
    rows = conn.execute(
        "SELECT type, name FROM sqlite_master WHERE name LIKE 'lib\\_%' ESCAPE '\\' "
        "AND type IN ('table', 'trigger') AND name NOT LIKE 'lib\\_fts\\_%' ESCAPE '\\'"
    ).fetchall()
    for kind, name in rows:
        if kind == "trigger":
            conn.execute(f'DROP TRIGGER IF EXISTS "{name}"')
    for kind, name in rows:
        if kind == "table":
            conn.execute(f'DROP TABLE IF EXISTS "{name}"')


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
