"""The SQLite store of every user event.

    store = Store.open(data_dir)
    pid = store.log_presented("alice", "idle", "kinetic", refs, context="search")
    store.log_try("alice", pid, refs[3])

Every write is one ``BEGIN IMMEDIATE`` transaction committed (``synchronous=FULL``) before the
method returns, so whatever a method returned is on disk. The store is thread-safe: each thread
gets its own connection; SQLite's WAL lets readers run beside the one writer.
"""

from __future__ import annotations

import contextlib
import json
import sqlite3
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from kuri_customizer import dbhealth as health
from kuri_customizer import paths
from kuri_customizer.errors import KuriError, NotFoundError, ValidationError
from kuri_customizer.names import (
    BehaviorRef,
    Modality,
    Signal,
    parse_modality,
    parse_signal,
)
from kuri_customizer.store import queries
from kuri_customizer.store.records import (
    CONTEXTS,
    User,
    UserLike,
)
from kuri_customizer.store.schema import migrate

RefLike = str | BehaviorRef
MAX_NAME = 64


def validate_user_name(name: str) -> str:
    """Return ``name`` stripped if it is a usable user name (1-64 printable characters).

    Raises:
        ValidationError: naming the field and what was expected.
    """
    text = str(name).strip() if name is not None else ""
    if not text or len(text) > MAX_NAME or any(not ch.isprintable() for ch in text):
        raise ValidationError(
            f"user: invalid name {name!r}; expected 1-{MAX_NAME} printable characters"
        )
    return text


class Store(queries.StoreReads):
    """Users, sessions and every customization event in one SQLite file."""

    def __init__(
        self, path: Path, *, timeout_s: float = health.BUSY_TIMEOUT_S, create_users: bool = True
    ) -> None:
        """Open (creating and migrating) the database at ``path``.

        Args:
            path: the SQLite file (normally ``paths.database_path(data_dir)``).
            timeout_s: how long one attempt of a write waits for another writer's lock
                (``health.BUSY_ATTEMPTS`` attempts, then ``DatabaseBusyError``).
            create_users: whether logging an event for an unknown user creates them (the
                app passes False: a profile deleted while its page is open stays deleted;
                only :meth:`user` creates one then).

        Raises:
            KuriError: when the file cannot be opened or is not a usable database: damaged
                (``PRAGMA quick_check``), or empty in a data directory used before.
        """
        self.path = Path(path)
        self._timeout_s = timeout_s
        self._local = threading.local()
        # one connection per live thread; those of threads that ended are closed (a server
        # that starts a thread per page would otherwise keep one connection per page)
        self._conns: list[tuple[threading.Thread, sqlite3.Connection]] = []
        self._conns_lock = threading.Lock()
        self._closed = False
        self.create_users = create_users
        try:
            health.check_database(self.path)
            self.previous_version = migrate(self._conn(), path=self.path)
        except KuriError:
            self.close()
            raise
        except sqlite3.DatabaseError as exc:
            self.close()
            if health.is_busy(exc) or health.is_damage(exc):
                raise health.as_kuri_error(exc, self.path) from exc
            raise KuriError(f"database {self.path}: cannot open it ({exc})") from exc

    @classmethod
    def open(cls, data_dir: Path | str, **kwargs: Any) -> Store:
        """Open the store of a data directory (``kuri.sqlite3`` inside it)."""
        root = Path(data_dir)
        root.mkdir(parents=True, exist_ok=True)
        return cls(paths.database_path(root), **kwargs)

    # -- connections ---------------------------------------------------------------------

    def _conn(self) -> sqlite3.Connection:
        if self._closed:
            raise KuriError(f"database {self.path}: the store is closed")
        conn = getattr(self._local, "conn", None)
        if conn is None:
            try:
                conn = sqlite3.connect(
                    self.path,
                    timeout=self._timeout_s,
                    isolation_level=None,
                    check_same_thread=False,
                )
                health.enable_wal(conn, path=self.path)
                conn.execute("PRAGMA synchronous=FULL")
                conn.execute("PRAGMA foreign_keys=ON")
                conn.execute(f"PRAGMA busy_timeout={int(self._timeout_s * 1000)}")
            except sqlite3.DatabaseError as exc:
                raise KuriError(f"database {self.path}: cannot open it ({exc})") from exc
            self._local.conn = conn
            with self._conns_lock:
                dead = [c for t, c in self._conns if not t.is_alive()]
                self._conns = [(t, c) for t, c in self._conns if t.is_alive()]
                self._conns.append((threading.current_thread(), conn))
            for old in dead:
                with contextlib.suppress(sqlite3.Error):
                    old.close()
        return conn

    @contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        conn = self._conn()
        health.begin_immediate(conn, path=self.path)
        try:
            yield conn
            conn.execute("COMMIT")
        except sqlite3.Error as exc:
            with contextlib.suppress(sqlite3.Error):
                conn.execute("ROLLBACK")
            raise health.as_kuri_error(exc, self.path) from exc
        except BaseException:
            with contextlib.suppress(sqlite3.Error):
                conn.execute("ROLLBACK")
            raise

    def close(self) -> None:
        """Close every connection (further calls raise KuriError)."""
        self._closed = True
        with self._conns_lock:
            conns, self._conns = [c for _, c in self._conns], []
        for conn in conns:
            with contextlib.suppress(sqlite3.Error):
                conn.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- users ---------------------------------------------------------------------------

    def user(self, name: UserLike, *, create: bool = True) -> User:
        """The user called ``name``, created when missing and ``create``.

        Raises:
            NotFoundError: when the user does not exist and ``create`` is False.
            ValidationError: for an unusable name.
        """
        if isinstance(name, User):
            name = name.name
        name = validate_user_name(name)
        row = (
            self._conn()
            .execute("SELECT id, name, created FROM users WHERE name = ?", (name,))
            .fetchone()
        )
        if row is not None:
            return User(*row)
        if not create:
            raise NotFoundError(f"user: no user named {name!r}")
        with self._write() as conn:
            conn.execute(
                "INSERT OR IGNORE INTO users (name, created) VALUES (?, ?)", (name, time.time())
            )
            row = conn.execute(
                "SELECT id, name, created FROM users WHERE name = ?", (name,)
            ).fetchone()
        return User(*row)

    def list_users(self) -> list[User]:
        """Every user, in creation order."""
        rows = self._conn().execute("SELECT id, name, created FROM users ORDER BY id").fetchall()
        return [User(*r) for r in rows]

    def delete_user(self, name: UserLike) -> dict[str, int]:
        """Delete the user and every row that belongs to them; returns rows removed per table.

        Raises:
            NotFoundError: when there is no such user.
        """
        user = self.user(name, create=False)
        counts: dict[str, int] = {}
        with self._write() as conn:
            for table in queries.USER_TABLES:
                (n,) = conn.execute(
                    f"SELECT COUNT(*) FROM {table} WHERE user_id = ?", (user.id,)
                ).fetchone()
                counts[table] = int(n)
            conn.execute("DELETE FROM users WHERE id = ?", (user.id,))
        return counts

    def record_file(self, user: UserLike, relpath: str, *, kind: str) -> None:
        """Record that ``relpath`` (relative to the data directory, POSIX) belongs to ``user``.

        ``user delete`` removes exactly the files recorded for that user (and their personal
        models, named by :func:`kuri_customizer.paths.user_file_key`), nothing else.

        Raises:
            NotFoundError: no such user. ValidationError: an absolute path or one with ``..``.
        """
        rel = str(relpath)
        parts = rel.split("/")
        if not rel or rel.startswith("/") or ".." in parts or "\\" in rel:
            raise ValidationError(f"user file: {rel!r} must be a relative path in the data dir")
        uid = self.user(user, create=False).id
        with self._write() as conn:
            conn.execute(
                "INSERT INTO user_files (path, user_id, kind, created) VALUES (?, ?, ?, ?)"
                " ON CONFLICT(path) DO UPDATE SET user_id = excluded.user_id,"
                " kind = excluded.kind, created = excluded.created",
                (rel, uid, str(kind), time.time()),
            )

    def user_file_paths(self, user: UserLike) -> list[str]:
        """The data-directory-relative paths recorded as ``user``'s (see :meth:`record_file`)."""
        uid = self.user(user, create=False).id
        rows = self._conn().execute(
            "SELECT path FROM user_files WHERE user_id = ? ORDER BY path", (uid,)
        )
        return [str(r[0]) for r in rows]

    def rename_user(self, name: UserLike, new_name: str) -> User:
        """Rename a user (their events follow).

        Raises:
            NotFoundError: no such user. ValidationError: bad or taken new name.
        """
        user = self.user(name, create=False)
        new_name = validate_user_name(new_name)
        with self._write() as conn:
            if conn.execute("SELECT 1 FROM users WHERE name = ?", (new_name,)).fetchone():
                raise ValidationError(f"user: the name {new_name!r} is already taken")
            conn.execute("UPDATE users SET name = ? WHERE id = ?", (new_name, user.id))
        return User(user.id, new_name, user.created)

    def _uid(self, user: UserLike) -> tuple[int, str]:
        try:
            u = self.user(user, create=self.create_users)
        except NotFoundError:
            name = user.name if isinstance(user, User) else str(user)
            raise NotFoundError(
                f"user: the profile {name!r} no longer exists (it was deleted); "
                "choose or create a profile"
            ) from None
        return u.id, u.name

    # -- sessions ------------------------------------------------------------------------

    def start_session(self, user: UserLike, *, client: str | None = None) -> int:
        """Record that ``user`` started working (a page connected); returns the session id."""
        uid, _ = self._uid(user)
        with self._write() as conn:
            cur = conn.execute(
                "INSERT INTO sessions (user_id, started, client) VALUES (?, ?, ?)",
                (uid, time.time(), client),
            )
        return int(cur.lastrowid or 0)

    def last_user(self) -> str | None:
        """The profile whose page session started last (None before any)."""
        row = (
            self._conn()
            .execute(
                "SELECT users.name FROM sessions JOIN users ON users.id = sessions.user_id"
                " ORDER BY sessions.id DESC LIMIT 1"
            )
            .fetchone()
        )
        return str(row[0]) if row else None

    def end_session(self, session_id: int) -> None:
        """Record the end of a session (idempotent)."""
        with self._write() as conn:
            conn.execute(
                "UPDATE sessions SET ended = ? WHERE id = ? AND ended IS NULL",
                (time.time(), int(session_id)),
            )

    # -- events --------------------------------------------------------------------------

    def log_search(
        self,
        user: UserLike,
        signal: str | Signal,
        modality: str | Modality,
        query: str,
        tags: Sequence[str] = (),
        *,
        session: int | None = None,
    ) -> int:
        """Log a search (text and tag filters); returns its id."""
        sig, mod = parse_signal(signal), parse_modality(modality)
        uid, _ = self._uid(user)
        tag_list = [str(t) for t in tags]
        with self._write() as conn:
            cur = conn.execute(
                "INSERT INTO searches (user_id, session_id, time, signal, modality, query, tags)"
                " VALUES (?, ?, ?, ?, ?, ?, ?)",
                (uid, session, time.time(), sig.value, mod.value, str(query), json.dumps(tag_list)),
            )
        return int(cur.lastrowid or 0)

    def log_presented(
        self,
        user: UserLike,
        signal: str | Signal,
        modality: str | Modality,
        refs: Sequence[RefLike],
        *,
        context: str,
        search_id: int | None = None,
        session: int | None = None,
    ) -> int:
        """Log the options a page showed together, in display order; returns the set id.

        Raises:
            ValidationError: bad signal, modality, context, ref, a ref of another modality,
                a repeated ref or an empty set.
        """
        sig, mod = parse_signal(signal), parse_modality(modality)
        if context not in CONTEXTS:
            raise ValidationError(
                f"context: unknown {context!r}; expected one of {', '.join(CONTEXTS)}"
            )
        shown = _refs(refs, mod, field="refs")
        if not shown:
            raise ValidationError("refs: a presented set needs at least one behavior")
        if len(set(shown)) != len(shown):
            raise ValidationError("refs: a presented set lists a behavior twice")
        uid, _ = self._uid(user)
        with self._write() as conn:
            cur = conn.execute(
                "INSERT INTO presented_sets (user_id, session_id, search_id, time, signal,"
                " modality, context) VALUES (?, ?, ?, ?, ?, ?, ?)",
                (uid, session, search_id, time.time(), sig.value, mod.value, context),
            )
            set_id = int(cur.lastrowid or 0)
            conn.executemany(
                "INSERT INTO presented_items (set_id, position, ref) VALUES (?, ?, ?)",
                [(set_id, i, str(r)) for i, r in enumerate(shown)],
            )
        return set_id

    def log_try(self, user: UserLike, presented_id: int, ref: RefLike) -> int:
        """Log an exploratory action: ``ref`` of presented set ``presented_id`` was tried.

        Raises:
            NotFoundError: no such presented set for this user.
            ValidationError: ``ref`` is not one of the set's options.
        """
        uid, name = self._uid(user)
        r = BehaviorRef.parse(ref, field="ref")
        with self._write() as conn:
            row = conn.execute(
                "SELECT 1 FROM presented_sets WHERE id = ? AND user_id = ?",
                (int(presented_id), uid),
            ).fetchone()
            if row is None:
                raise NotFoundError(f"presented set: no set {presented_id} for user {name!r}")
            if not conn.execute(
                "SELECT 1 FROM presented_items WHERE set_id = ? AND ref = ?",
                (int(presented_id), str(r)),
            ).fetchone():
                raise ValidationError(f"ref: {r} was not shown in presented set {presented_id}")
            cur = conn.execute(
                "INSERT INTO tries (user_id, set_id, time, ref) VALUES (?, ?, ?, ?)",
                (uid, int(presented_id), time.time(), str(r)),
            )
        return int(cur.lastrowid or 0)

    def log_query_answer(
        self,
        user: UserLike,
        signal: str | Signal,
        modality: str | Modality,
        options: Sequence[RefLike],
        choice: RefLike | None,
        *,
        presented_id: int | None = None,
        session: int | None = None,
    ) -> int:
        """Log a quick-choice answer; ``choice`` None means "none of these". Returns its id.

        Raises:
            ValidationError: bad refs, fewer than two options, or a choice not among them.
        """
        sig, mod = parse_signal(signal), parse_modality(modality)
        opts = _refs(options, mod, field="options")
        if len(opts) < 2 or len(set(opts)) != len(opts):
            raise ValidationError("options: expected at least two distinct behaviors")
        chosen = None if choice is None else BehaviorRef.parse(choice, field="choice")
        if chosen is not None and chosen not in opts:
            raise ValidationError(f"choice: {chosen} is not one of the options")
        uid, _ = self._uid(user)
        with self._write() as conn:
            cur = conn.execute(
                "INSERT INTO query_answers (user_id, session_id, set_id, time, signal, modality,"
                " options, choice) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    uid,
                    session,
                    presented_id,
                    time.time(),
                    sig.value,
                    mod.value,
                    json.dumps([str(r) for r in opts]),
                    None if chosen is None else str(chosen),
                ),
            )
        return int(cur.lastrowid or 0)

    def log_ranking(
        self,
        user: UserLike,
        signal: str | Signal,
        modality: str | Modality,
        worst_to_best: Sequence[RefLike],
        *,
        trial: int | None = None,
        conditions: Sequence[str | None] | None = None,
        session: int | None = None,
    ) -> int:
        """Log a ranking, least preferred first; returns its id.

        Raises:
            ValidationError: bad refs, fewer than two, repeats, or ``conditions`` of another
                length.
        """
        sig, mod = parse_signal(signal), parse_modality(modality)
        items = _refs(worst_to_best, mod, field="worst_to_best")
        if len(items) < 2 or len(set(items)) != len(items):
            raise ValidationError("worst_to_best: expected at least two distinct behaviors")
        conds = list(conditions) if conditions is not None else [None] * len(items)
        if len(conds) != len(items):
            raise ValidationError(
                f"conditions: expected {len(items)} entries (one per item), got {len(conds)}"
            )
        uid, _ = self._uid(user)
        with self._write() as conn:
            cur = conn.execute(
                "INSERT INTO rankings (user_id, session_id, time, signal, modality, trial)"
                " VALUES (?, ?, ?, ?, ?, ?)",
                (uid, session, time.time(), sig.value, mod.value, trial),
            )
            rid = int(cur.lastrowid or 0)
            conn.executemany(
                "INSERT INTO ranking_items (ranking_id, position, ref, condition)"
                " VALUES (?, ?, ?, ?)",
                [
                    (rid, i, str(r), None if c is None else str(c))
                    for i, (r, c) in enumerate(zip(items, conds, strict=True))
                ],
            )
        return rid

    def finalize(
        self,
        user: UserLike,
        signal: str | Signal,
        modality: str | Modality,
        ref_or_none: RefLike | None,
        *,
        session: int | None = None,
    ) -> int:
        """Make ``ref_or_none`` the user's current choice (None = leave the modality out)."""
        choice = {parse_signal(signal): {parse_modality(modality): ref_or_none}}
        return self.finalize_many(user, choice, session=session)[0]

    def finalize_many(
        self,
        user: UserLike,
        choices: Mapping[Signal, Mapping[Modality, RefLike | None]],
        *,
        session: int | None = None,
    ) -> list[int]:
        """Finalize several (signal, modality) pairs in one transaction (all or nothing)."""
        rows = []
        for signal, per in choices.items():
            sig = parse_signal(signal)
            for modality, ref in per.items():
                mod = parse_modality(modality)
                r = None if ref is None else _refs([ref], mod, field=f"{sig.value}.{mod.value}")[0]
                rows.append((sig.value, mod.value, None if r is None else str(r)))
        uid, _ = self._uid(user)
        ids = []
        with self._write() as conn:
            for sig_v, mod_v, ref_v in rows:
                cur = conn.execute(
                    "INSERT INTO finalizations (user_id, session_id, time, signal, modality, ref)"
                    " VALUES (?, ?, ?, ?, ?, ?)",
                    (uid, session, time.time(), sig_v, mod_v, ref_v),
                )
                ids.append(int(cur.lastrowid or 0))
        return ids

    def undo_last(
        self, user: UserLike, signal: str | Signal
    ) -> tuple[str, Modality, BehaviorRef | None] | None:
        """Take back the user's newest kept choice (finalization) or quick-choice answer for
        ``signal``: its row is deleted in one transaction, so the choice before it (or none)
        is current again. Returns (``"finalization"`` or ``"answer"``, modality, the ref that
        was kept or chosen), or None when there is nothing to undo."""
        sig = parse_signal(signal)
        uid, _ = self._uid(user)
        with self._write() as conn:
            newest = []
            for table, col in (("finalizations", "ref"), ("query_answers", "choice")):
                row = conn.execute(
                    f"SELECT time, id, modality, {col} FROM {table}"  # noqa: S608 - fixed names
                    " WHERE user_id = ? AND signal = ? ORDER BY time DESC, id DESC LIMIT 1",
                    (uid, sig.value),
                ).fetchone()
                if row is not None:
                    newest.append((float(row[0]), table, int(row[1]), str(row[2]), row[3]))
            if not newest:
                return None
            _, table, row_id, mod, ref = max(newest)
            conn.execute(f"DELETE FROM {table} WHERE id = ?", (row_id,))  # noqa: S608
        kind = "finalization" if table == "finalizations" else "answer"
        return kind, parse_modality(mod), None if ref is None else BehaviorRef.parse(ref)

    def ui_state(self, user: UserLike) -> dict:
        """The user's saved page state ({} when none)."""
        uid, _ = self._uid(user)
        row = (
            self._conn().execute("SELECT state FROM ui_state WHERE user_id = ?", (uid,)).fetchone()
        )
        return json.loads(row[0]) if row else {}

    def set_ui_state(self, user: UserLike, state: dict) -> None:
        """Replace the user's saved page state (JSON-serializable dict).

        Raises:
            ValidationError: when ``state`` is not a JSON-serializable dict.
        """
        if not isinstance(state, dict):
            raise ValidationError("ui_state: expected a JSON object (dict)")
        try:
            text = json.dumps(state, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise ValidationError(f"ui_state: not JSON-serializable ({exc})") from exc
        uid, _ = self._uid(user)
        with self._write() as conn:
            conn.execute(
                "INSERT INTO ui_state (user_id, state, updated) VALUES (?, ?, ?)"
                " ON CONFLICT(user_id) DO UPDATE SET state = excluded.state,"
                " updated = excluded.updated",
                (uid, text, time.time()),
            )


def _refs(refs: Sequence[RefLike], modality: Modality, *, field: str) -> list[BehaviorRef]:
    if isinstance(refs, (str, BehaviorRef)):
        raise ValidationError(f"{field}: expected a list of behavior references")
    out = []
    for i, text in enumerate(refs):
        ref = BehaviorRef.parse(text, field=f"{field}[{i}]")
        if ref.modality != modality:
            raise ValidationError(
                f"{field}[{i}]: {ref} is a {ref.modality.value} behavior; expected {modality.value}"
            )
        out.append(ref)
    return out
