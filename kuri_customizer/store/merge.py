"""Copy one user's rows from another store database (for ``study merge``), remapping ids."""

from __future__ import annotations

import shutil
import sqlite3
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from kuri_customizer.errors import KuriError, NotFoundError
from kuri_customizer.store.schema import SCHEMA_VERSION, current_version
from kuri_customizer.store.store import Store

# (table, its own id column or None, {column: table whose id it references}) in dependency order.
_PLAN: tuple[tuple[str, str | None, dict[str, str]], ...] = (
    ("sessions", "id", {"user_id": "users"}),
    ("searches", "id", {"user_id": "users", "session_id": "sessions"}),
    (
        "presented_sets",
        "id",
        {"user_id": "users", "session_id": "sessions", "search_id": "searches"},
    ),
    ("presented_items", None, {"set_id": "presented_sets"}),
    ("tries", "id", {"user_id": "users", "set_id": "presented_sets"}),
    (
        "query_answers",
        "id",
        {"user_id": "users", "session_id": "sessions", "set_id": "presented_sets"},
    ),
    ("rankings", "id", {"user_id": "users", "session_id": "sessions"}),
    ("ranking_items", None, {"ranking_id": "rankings"}),
    ("finalizations", "id", {"user_id": "users", "session_id": "sessions"}),
    ("ui_state", None, {"user_id": "users"}),
)
_PARENT = {
    "presented_items": ("set_id", "presented_sets"),
    "ranking_items": ("ranking_id", "rankings"),
}


@contextmanager
def open_source(data_dir: Path) -> Iterator[sqlite3.Connection]:
    """A read-only connection to another data directory's store, at the current schema.

    An older database is migrated in a temporary copy; the source is never written.

    Raises:
        NotFoundError: no database there. KuriError: unreadable or from a newer version.
    """
    db = Path(data_dir) / "kuri.sqlite3"
    if not db.is_file():
        raise NotFoundError(f"{data_dir}: no kuri.sqlite3 in this folder (not a data directory)")
    tmp: str | None = None
    try:
        conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
        version = current_version(conn)
        if version > SCHEMA_VERSION:
            raise KuriError(
                f"{db}: store schema version {version} is newer than this program's "
                f"{SCHEMA_VERSION}; upgrade kuri-customizer"
            )
        if version < SCHEMA_VERSION:
            conn.close()
            tmp = tempfile.mkdtemp(prefix="kuri-merge-")
            copy = Path(tmp) / "kuri.sqlite3"
            src = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
            dst = sqlite3.connect(copy)
            src.backup(dst)
            src.close()
            dst.close()
            Store(copy).close()
            conn = sqlite3.connect(copy)
    except sqlite3.DatabaseError as exc:
        raise KuriError(f"{db}: cannot read it ({exc})") from exc
    try:
        yield conn
    finally:
        conn.close()
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def copy_user(src: sqlite3.Connection, dst: Store, src_name: str, new_name: str) -> dict[str, int]:
    """Copy every row of ``src_name`` in ``src`` into ``dst`` as a new user ``new_name``.

    One transaction on ``dst``; times and order are kept, ids are remapped. Returns rows per
    table.

    Raises:
        NotFoundError: no such user in ``src``. KuriError: ``new_name`` exists in ``dst``.
    """
    row = src.execute("SELECT id, created FROM users WHERE name = ?", (src_name,)).fetchone()
    if row is None:
        raise NotFoundError(f"user: no user named {src_name!r} in the source")
    src_uid, created = row
    counts: dict[str, int] = {}
    with dst._write() as conn:
        if conn.execute("SELECT 1 FROM users WHERE name = ?", (new_name,)).fetchone():
            raise KuriError(f"user: {new_name!r} already exists in the target")
        cur = conn.execute("INSERT INTO users (name, created) VALUES (?, ?)", (new_name, created))
        maps: dict[str, dict[int, int]] = {"users": {src_uid: int(cur.lastrowid or 0)}}
        for table, id_col, fks in _PLAN:
            cols = [r[1] for r in src.execute(f"PRAGMA table_info({table})")]
            if table in _PARENT:
                fk, parent = _PARENT[table]
                wanted = list(maps.get(parent, {}))
                rows = []
                for chunk in range(0, len(wanted), 500):
                    ids = wanted[chunk : chunk + 500]
                    rows += src.execute(
                        f"SELECT {', '.join(cols)} FROM {table} WHERE {fk} IN"
                        f" ({', '.join('?' * len(ids))})",
                        ids,
                    ).fetchall()
            else:
                rows = src.execute(
                    f"SELECT {', '.join(cols)} FROM {table} WHERE user_id = ? ORDER BY rowid",
                    (src_uid,),
                ).fetchall()
            maps.setdefault(table, {})
            out_cols = [c for c in cols if c != id_col]
            sql = (
                f"INSERT INTO {table} ({', '.join(out_cols)})"
                f" VALUES ({', '.join('?' * len(out_cols))})"
            )
            for values in rows:
                record = dict(zip(cols, values, strict=True))
                for col, ref_table in fks.items():
                    if record.get(col) is not None:
                        record[col] = maps[ref_table].get(record[col])
                cur = conn.execute(sql, [record[c] for c in out_cols])
                if id_col is not None:
                    maps[table][record[id_col]] = int(cur.lastrowid or 0)
            counts[table] = len(rows)
    return counts
