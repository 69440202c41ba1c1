"""Checks of ``kuri.sqlite3`` before anything is written into it, and SQLite errors as one line.

    check_database(db_path)          # once per process and file: KuriError if unusable
    begin_immediate(conn, path=...)  # bounded retries while another process writes
    enable_wal(conn, path=...)       # WAL mode, retried while another opener converts the file
    raise as_kuri_error(exc, db_path)

- A **zero-length** database in a data directory that shows earlier use (trained models,
  exports, a write-ahead log) is refused: starting over would silently lose every user.
- A **damaged** database (``PRAGMA quick_check`` fails or SQLite says it is malformed) is
  refused before any write, with how to recover (``kuri-customizer doctor``).
- A database **busy** with another process's write transaction is retried a bounded number of
  times, then reported as one line.
"""

from __future__ import annotations

import sqlite3
import threading
import time
from pathlib import Path

from kuri_customizer.errors import KuriError

BUSY_TIMEOUT_S = 5.0
"""How long one attempt waits for another writer's lock (SQLite's busy timeout)."""
BUSY_ATTEMPTS = 3
"""Attempts before giving up (so a write waits at most about 15 s)."""

_checked: set[tuple[str, int]] = set()
_checked_lock = threading.Lock()


class DatabaseBusyError(KuriError):
    """Another process holds the write lock for longer than the retries allow."""


class DatabaseDamagedError(KuriError):
    """The database file fails SQLite's checks; nothing is written into it."""


def busy_message(path: Path | str) -> str:
    """The one line for a database that stayed locked."""
    return (
        f"the data directory is busy: another kuri-customizer is writing to {path}; "
        "try again when it has finished"
    )


def damaged_message(path: Path | str, detail: str) -> str:
    """The one line for a damaged database."""
    return (
        f"database {path} is damaged ({detail}); nothing was written to it. Run "
        f"`kuri-customizer doctor --data-dir {Path(path).parent}` to salvage the users' data "
        "into a new file (the damaged one is kept beside it)"
    )


def is_busy(exc: BaseException) -> bool:
    """Whether ``exc`` is SQLite's "database is locked/busy"."""
    text = str(exc).lower()
    return isinstance(exc, sqlite3.OperationalError) and ("locked" in text or "busy" in text)


def is_damage(exc: BaseException) -> bool:
    """Whether ``exc`` says the file is damaged (not a lock, a full disk or a read-only file)."""
    if not isinstance(exc, sqlite3.DatabaseError) or is_busy(exc):
        return False
    if isinstance(
        exc,
        (
            sqlite3.IntegrityError,
            sqlite3.ProgrammingError,
            sqlite3.InterfaceError,
            sqlite3.DataError,
            sqlite3.NotSupportedError,
        ),
    ):
        return False  # a constraint or a misuse, not a damaged file
    text = str(exc).lower()
    if isinstance(exc, sqlite3.OperationalError):
        return "malformed" in text or "vtable constructor failed" in text or "corrupt" in text
    return "readonly" not in text and "disk is full" not in text


def as_kuri_error(exc: sqlite3.Error, path: Path | str) -> KuriError:
    """``exc`` as one user-facing line."""
    if is_busy(exc):
        return DatabaseBusyError(busy_message(path))
    if is_damage(exc):
        return DatabaseDamagedError(damaged_message(path, " ".join(str(exc).split())))
    return KuriError(f"database {path}: {' '.join(str(exc).split())}")


def earlier_use(root: Path) -> list[str]:
    """Signs that a data directory was used before: models, exports, a non-empty WAL."""
    signs = []
    for name in ("models", "exports"):
        folder = root / name
        if folder.is_dir() and any(p.is_file() for p in folder.rglob("*")):
            signs.append(f"{name}/")
    wal = root / "kuri.sqlite3-wal"
    if wal.is_file() and wal.stat().st_size > 0:
        signs.append(wal.name)
    return signs


def check_database(db_path: Path, *, force: bool = False) -> None:
    """Refuse a zero-length database with signs of earlier use, or a damaged one.

    Runs ``PRAGMA quick_check`` once per process and file (tens of ms on a built library).

    Raises:
        KuriError: naming the file, what is wrong and how to recover.
    """
    path = Path(db_path)
    try:
        st = path.stat()
    except OSError:
        return  # missing: a new database (or an error the connection reports)
    key = (str(path.resolve()), st.st_ino)
    if not force and st.st_size > 0:
        with _checked_lock:
            if key in _checked:
                return
    if st.st_size == 0:
        signs = earlier_use(path.parent)
        if signs:
            raise KuriError(
                f"database {path} is empty (0 bytes), but this data directory was used before "
                f"({', '.join(signs)}): every user and event would be lost. Restore the file "
                f"from a backup, or, to start fresh on purpose, move it aside "
                f"(mv {path} {path}.empty)"
            )
        return
    detail = quick_check(path)
    if detail is not None:
        raise DatabaseDamagedError(damaged_message(path, detail))
    with _checked_lock:
        _checked.add(key)


def quick_check(path: Path) -> str | None:
    """None when ``PRAGMA quick_check`` passes, else its first finding (one line)."""
    try:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=BUSY_TIMEOUT_S)
    except sqlite3.Error as exc:
        return f"cannot open it: {exc}"
    try:
        rows = conn.execute("PRAGMA quick_check(3)").fetchall()
    except sqlite3.DatabaseError as exc:
        if is_busy(exc):
            return None  # a writer mid-checkpoint; the write path reports a lasting lock
        return " ".join(str(exc).split())
    finally:
        conn.close()
    if rows and rows[0][0] == "ok":
        return None
    text = "; ".join(str(r[0]) for r in rows)
    return "PRAGMA quick_check: " + " ".join(text.split())[:200]


def forget(db_path: Path) -> None:
    """Drop the cached result of :func:`check_database` for a file (after doctor replaced it)."""
    with _checked_lock:
        _checked.difference_update({k for k in _checked if k[0] == str(Path(db_path).resolve())})


def begin_immediate(conn: sqlite3.Connection, *, path: Path | str) -> None:
    """``BEGIN IMMEDIATE`` with :data:`BUSY_ATTEMPTS` bounded attempts.

    Raises:
        DatabaseBusyError: still locked after the last attempt.
        DatabaseDamagedError / KuriError: any other SQLite error, as one line.
    """
    for attempt in range(BUSY_ATTEMPTS):
        try:
            conn.execute("BEGIN IMMEDIATE")
            return
        except sqlite3.Error as exc:
            if not is_busy(exc):
                raise as_kuri_error(exc, path) from exc
            if attempt + 1 < BUSY_ATTEMPTS:
                time.sleep(0.05 * (attempt + 1))
    raise DatabaseBusyError(busy_message(path))


WAL_DEADLINE_S = BUSY_TIMEOUT_S
"""How long :func:`enable_wal` keeps retrying a journal-mode change that another opener blocks."""


def enable_wal(conn: sqlite3.Connection, *, path: Path | str) -> None:
    """Put ``conn``'s database in WAL mode, retrying while another connection converts it.

    Changing the journal mode of a new file needs an exclusive lock, and SQLite answers
    "database is locked" at once (its busy handler is not called) when two openers race on
    it. A file already in WAL mode needs no lock, so the retries only run on first use.

    Raises:
        DatabaseBusyError: still locked after :data:`WAL_DEADLINE_S`.
        DatabaseDamagedError / KuriError: any other SQLite error, as one line.
    """
    deadline = time.monotonic() + WAL_DEADLINE_S
    delay = 0.005
    while True:
        try:
            row = conn.execute("PRAGMA journal_mode=WAL").fetchone()
        except sqlite3.Error as exc:
            if not is_busy(exc):
                raise as_kuri_error(exc, path) from exc
            if time.monotonic() + delay > deadline:
                raise DatabaseBusyError(busy_message(path)) from exc
            time.sleep(delay)
            delay = min(delay * 2, 0.1)
            continue
        if row is None or str(row[0]).lower() != "wal":
            mode = None if row is None else row[0]
            raise KuriError(f"database {path}: cannot switch it to WAL mode (journal mode {mode})")
        return
