"""The store's tables and their ordered migrations.

Every migration is one transaction that also records its version in ``schema_version``; a
database is brought from whatever version it holds to :data:`SCHEMA_VERSION` by running the
missing migrations in order. The library's ``lib_*`` tables in the same file are not touched.
See docs/data-schema.md for the meaning of every column.
"""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from kuri_customizer.dbhealth import begin_immediate
from kuri_customizer.errors import KuriError

_V1 = """
CREATE TABLE users (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    created REAL NOT NULL
);
CREATE TABLE sessions (
    id INTEGER PRIMARY KEY,
    user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
    started REAL NOT NULL,
    ended REAL,
    client TEXT
);
CREATE TABLE searches (
    id INTEGER PRIMARY KEY,
    user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
    session_id INTEGER REFERENCES sessions(id) ON DELETE SET NULL,
    time REAL NOT NULL,
    signal TEXT NOT NULL,
    modality TEXT NOT NULL,
    query TEXT NOT NULL,
    tags TEXT NOT NULL
);
CREATE TABLE presented_sets (
    id INTEGER PRIMARY KEY,
    user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
    session_id INTEGER REFERENCES sessions(id) ON DELETE SET NULL,
    search_id INTEGER REFERENCES searches(id) ON DELETE SET NULL,
    time REAL NOT NULL,
    signal TEXT NOT NULL,
    modality TEXT NOT NULL,
    context TEXT NOT NULL CHECK (context IN ('search', 'query', 'ranking', 'suggestions'))
);
CREATE TABLE presented_items (
    set_id INTEGER NOT NULL REFERENCES presented_sets(id) ON DELETE CASCADE,
    position INTEGER NOT NULL,
    ref TEXT NOT NULL,
    PRIMARY KEY (set_id, position)
);
CREATE TABLE tries (
    id INTEGER PRIMARY KEY,
    user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
    set_id INTEGER NOT NULL REFERENCES presented_sets(id) ON DELETE CASCADE,
    time REAL NOT NULL,
    ref TEXT NOT NULL
);
CREATE TABLE query_answers (
    id INTEGER PRIMARY KEY,
    user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
    session_id INTEGER REFERENCES sessions(id) ON DELETE SET NULL,
    set_id INTEGER REFERENCES presented_sets(id) ON DELETE SET NULL,
    time REAL NOT NULL,
    signal TEXT NOT NULL,
    modality TEXT NOT NULL,
    options TEXT NOT NULL,
    choice TEXT
);
CREATE TABLE rankings (
    id INTEGER PRIMARY KEY,
    user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
    session_id INTEGER REFERENCES sessions(id) ON DELETE SET NULL,
    time REAL NOT NULL,
    signal TEXT NOT NULL,
    modality TEXT NOT NULL,
    trial INTEGER
);
CREATE TABLE ranking_items (
    ranking_id INTEGER NOT NULL REFERENCES rankings(id) ON DELETE CASCADE,
    position INTEGER NOT NULL,
    ref TEXT NOT NULL,
    condition TEXT,
    PRIMARY KEY (ranking_id, position)
);
CREATE TABLE finalizations (
    id INTEGER PRIMARY KEY,
    user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
    session_id INTEGER REFERENCES sessions(id) ON DELETE SET NULL,
    time REAL NOT NULL,
    signal TEXT NOT NULL,
    modality TEXT NOT NULL,
    ref TEXT
);
CREATE TABLE ui_state (
    user_id INTEGER PRIMARY KEY REFERENCES users(id) ON DELETE CASCADE,
    state TEXT NOT NULL,
    updated REAL NOT NULL
);
CREATE INDEX searches_user ON searches(user_id, time);
CREATE INDEX presented_user ON presented_sets(user_id, signal, modality, time);
CREATE INDEX tries_set ON tries(set_id, time);
CREATE INDEX tries_user ON tries(user_id, time);
CREATE INDEX query_answers_user ON query_answers(user_id, time);
CREATE INDEX rankings_user ON rankings(user_id, time);
CREATE INDEX finalizations_user ON finalizations(user_id, signal, modality, id);
"""


@dataclass(frozen=True)
class Migration:
    """One step of the schema."""

    version: int
    """Version the database has after this step."""
    description: str
    """What the step changes."""
    apply: Callable[[sqlite3.Connection], None]
    """Runs inside the migration's transaction."""


def _v1(conn: sqlite3.Connection) -> None:
    for statement in _V1.split(";"):
        if statement.strip():
            conn.execute(statement)


_V2 = """
CREATE TABLE user_files (
    path TEXT PRIMARY KEY,
    user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
    kind TEXT NOT NULL,
    created REAL NOT NULL
);
CREATE INDEX user_files_user ON user_files(user_id);
"""


def _v2(conn: sqlite3.Connection) -> None:
    for statement in _V2.split(";"):
        if statement.strip():
            conn.execute(statement)


MIGRATIONS: tuple[Migration, ...] = (
    Migration(1, "users, sessions and every customization event", _v1),
    Migration(2, "user_files: which files in the data directory belong to which user", _v2),
)
SCHEMA_VERSION = MIGRATIONS[-1].version
"""The store schema version this code writes."""


def current_version(conn: sqlite3.Connection) -> int:
    """The store schema version of an open database (0 when it has no store tables)."""
    row = conn.execute(
        "SELECT name FROM sqlite_master WHERE type = 'table' AND name = 'schema_version'"
    ).fetchone()
    if row is None:
        return 0
    row = conn.execute("SELECT MAX(version) FROM schema_version").fetchone()
    return int(row[0] or 0)


def migrate(conn: sqlite3.Connection, *, path: Path) -> int:
    """Bring the store tables of ``conn`` up to :data:`SCHEMA_VERSION`.

    Each missing migration runs in its own ``BEGIN IMMEDIATE`` transaction, so a crash between
    two leaves the database at the last completed version. Returns the version before.

    Raises:
        KuriError: when the database was written by a newer version of the store.
    """
    before = current_version(conn)  # a read: an up-to-date database takes no write lock
    if before > SCHEMA_VERSION:
        raise KuriError(
            f"database {path}: store schema version {before} is newer than this program's "
            f"{SCHEMA_VERSION}; upgrade kuri-customizer to open it"
        )
    if before == SCHEMA_VERSION:
        return before

    begin_immediate(conn, path=path)
    try:
        conn.execute(
            "CREATE TABLE IF NOT EXISTS schema_version ("
            "version INTEGER PRIMARY KEY, applied REAL NOT NULL, description TEXT NOT NULL)"
        )
        conn.execute("COMMIT")
    except BaseException:
        conn.execute("ROLLBACK")
        raise
    for step in MIGRATIONS:
        begin_immediate(conn, path=path)
        try:
            # Re-read inside the write lock: another process may have migrated meanwhile.
            if current_version(conn) >= step.version:
                conn.execute("COMMIT")
                continue
            step.apply(conn)
            conn.execute(
                "INSERT INTO schema_version (version, applied, description) VALUES (?, ?, ?)",
                (step.version, time.time(), step.description),
            )
            conn.execute("COMMIT")
        except BaseException:
            conn.execute("ROLLBACK")
            raise
    return before
