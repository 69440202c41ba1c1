"""Read queries of the store: rows → records. Functions take an open connection."""

from __future__ import annotations

import json
import sqlite3
from collections import defaultdict
from typing import Any

from kuri_customizer.errors import NotFoundError
from kuri_customizer.names import BehaviorRef, Modality, Signal, parse_modality, parse_signal
from kuri_customizer.store.records import (
    Event,
    Finalization,
    PresentedSet,
    QueryAnswer,
    Ranking,
    User,
    UserLike,
)

USER_TABLES: tuple[str, ...] = (
    "sessions",
    "searches",
    "presented_sets",
    "tries",
    "query_answers",
    "rankings",
    "finalizations",
    "ui_state",
)
"""Tables with a ``user_id`` column (items of sets and rankings go with their parent)."""


def _where(
    uid: int | None,
    signal: Signal | None = None,
    modality: Modality | None = None,
    *,
    prefix: str = "",
    extra: dict[str, Any] | None = None,
) -> tuple[str, list[Any]]:
    clauses: list[str] = []
    args: list[Any] = []
    if uid is not None:
        clauses.append(f"{prefix}user_id = ?")
        args.append(uid)
    if signal is not None:
        clauses.append(f"{prefix}signal = ?")
        args.append(signal.value)
    if modality is not None:
        clauses.append(f"{prefix}modality = ?")
        args.append(modality.value)
    for col, value in (extra or {}).items():
        if value is not None:
            clauses.append(f"{prefix}{col} = ?")
            args.append(value)
    return (" WHERE " + " AND ".join(clauses)) if clauses else "", args


def _ref(text: str | None) -> BehaviorRef | None:
    return None if text is None else BehaviorRef.parse(text)


def final_signals(
    conn: sqlite3.Connection, uid: int
) -> dict[Signal, dict[Modality, BehaviorRef | None]]:
    """Latest finalization per (signal, modality) of one user."""
    rows = conn.execute(
        "SELECT f.signal, f.modality, f.ref FROM finalizations f"
        " JOIN (SELECT signal, modality, MAX(id) AS id FROM finalizations WHERE user_id = ?"
        " GROUP BY signal, modality) latest ON latest.id = f.id",
        (uid,),
    ).fetchall()
    out: dict[Signal, dict[Modality, BehaviorRef | None]] = {}
    for sig, mod, ref in rows:
        out.setdefault(Signal(sig), {})[Modality(mod)] = _ref(ref)
    return {s: out[s] for s in Signal if s in out}


def finalizations(
    conn: sqlite3.Connection, uid: int | None, signal: Signal | None
) -> list[Finalization]:
    """Finalization history, oldest first."""
    where, args = _where(uid, signal, prefix="f.")
    rows = conn.execute(
        "SELECT f.id, u.name, f.signal, f.modality, f.time, f.ref, f.session_id"
        f" FROM finalizations f JOIN users u ON u.id = f.user_id{where} ORDER BY f.id",
        args,
    ).fetchall()
    return [
        Finalization(i, n, Signal(s), Modality(m), t, _ref(r), sess)
        for i, n, s, m, t, r, sess in rows
    ]


def presented_sets(
    conn: sqlite3.Connection,
    *,
    uid: int | None,
    signal: Signal | None,
    modality: Modality | None,
    context: str | None,
) -> list[PresentedSet]:
    """Presented sets with shown / explored / ignored refs, oldest first."""
    where, args = _where(uid, signal, modality, prefix="p.", extra={"context": context})
    sets = conn.execute(
        "SELECT p.id, u.name, p.signal, p.modality, p.context, p.time, p.session_id, p.search_id"
        f" FROM presented_sets p JOIN users u ON u.id = p.user_id{where} ORDER BY p.id",
        args,
    ).fetchall()
    if not sets:
        return []
    sub = f"SELECT p.id FROM presented_sets p{where}"
    items: dict[int, list[BehaviorRef]] = defaultdict(list)
    for set_id, ref in conn.execute(
        f"SELECT set_id, ref FROM presented_items WHERE set_id IN ({sub})"
        " ORDER BY set_id, position",
        args,
    ):
        items[set_id].append(BehaviorRef.parse(ref))
    tries: dict[int, list[tuple[BehaviorRef, float]]] = defaultdict(list)
    for set_id, ref, t in conn.execute(
        f"SELECT set_id, ref, time FROM tries WHERE set_id IN ({sub}) ORDER BY set_id, time, id",
        args,
    ):
        tries[set_id].append((BehaviorRef.parse(ref), float(t)))
    out = []
    for set_id, name, sig, mod, ctx, t, sess, search in sets:
        shown = tuple(items[set_id])
        explored = tuple(dict.fromkeys(r for r, _ in tries[set_id]))
        tried = set(explored)
        out.append(
            PresentedSet(
                id=set_id,
                user=name,
                signal=Signal(sig),
                modality=Modality(mod),
                context=ctx,
                time=float(t),
                shown=shown,
                explored=explored,
                ignored=tuple(r for r in shown if r not in tried),
                tries=tuple(tries[set_id]),
                session_id=sess,
                search_id=search,
            )
        )
    return out


def query_answers(
    conn: sqlite3.Connection, *, uid: int | None, signal: Signal | None, modality: Modality | None
) -> list[QueryAnswer]:
    """Quick-choice answers, oldest first."""
    where, args = _where(uid, signal, modality, prefix="q.")
    rows = conn.execute(
        "SELECT q.id, u.name, q.signal, q.modality, q.time, q.options, q.choice, q.set_id,"
        f" q.session_id FROM query_answers q JOIN users u ON u.id = q.user_id{where}"
        " ORDER BY q.id",
        args,
    ).fetchall()
    return [
        QueryAnswer(
            id=i,
            user=n,
            signal=Signal(s),
            modality=Modality(m),
            time=float(t),
            options=tuple(BehaviorRef.parse(r) for r in json.loads(opts)),
            choice=_ref(choice),
            presented_id=set_id,
            session_id=sess,
        )
        for i, n, s, m, t, opts, choice, set_id, sess in rows
    ]


def rankings(
    conn: sqlite3.Connection, *, uid: int | None, signal: Signal | None, modality: Modality | None
) -> list[Ranking]:
    """Rankings (worst → best), oldest first."""
    where, args = _where(uid, signal, modality, prefix="r.")
    rows = conn.execute(
        "SELECT r.id, u.name, r.signal, r.modality, r.time, r.trial, r.session_id"
        f" FROM rankings r JOIN users u ON u.id = r.user_id{where} ORDER BY r.id",
        args,
    ).fetchall()
    if not rows:
        return []
    items: dict[int, list[tuple[BehaviorRef, str | None]]] = defaultdict(list)
    for rid, ref, cond in conn.execute(
        "SELECT ranking_id, ref, condition FROM ranking_items WHERE ranking_id IN"
        f" (SELECT r.id FROM rankings r{where}) ORDER BY ranking_id, position",
        args,
    ):
        items[rid].append((BehaviorRef.parse(ref), cond))
    return [
        Ranking(
            id=i,
            user=n,
            signal=Signal(s),
            modality=Modality(m),
            time=float(t),
            worst_to_best=tuple(r for r, _ in items[i]),
            trial=trial,
            conditions=tuple(c for _, c in items[i]),
            session_id=sess,
        )
        for i, n, s, m, t, trial, sess in rows
    ]


def events(conn: sqlite3.Connection, *, uid: int | None, since: float | None) -> list[Event]:
    """Every event of the event tables, in time order (ties by kind, then id)."""
    where, args = _where(uid, prefix="x.")
    if since is not None:
        where += (" AND" if where else " WHERE") + " x.time >= ?"
        args.append(float(since))
    out: list[Event] = []

    def rows(table: str, cols: str) -> list[tuple]:
        return conn.execute(
            f"SELECT x.id, u.name, x.time, {cols} FROM {table} x"
            f" JOIN users u ON u.id = x.user_id{where}",
            args,
        ).fetchall()

    for i, n, t, s, m, q, tags in rows("searches", "x.signal, x.modality, x.query, x.tags"):
        data = {"query": q, "tags": json.loads(tags)}
        out.append(Event("search", i, n, t, Signal(s), Modality(m), data))
    for i, n, t, s, m, ctx, size in rows(
        "presented_sets",
        "x.signal, x.modality, x.context,"
        " (SELECT COUNT(*) FROM presented_items WHERE set_id = x.id)",
    ):
        out.append(
            Event("presented", i, n, t, Signal(s), Modality(m), {"context": ctx, "size": size})
        )
    for i, n, t, set_id, ref, s, m in rows(
        "tries",
        "x.set_id, x.ref, (SELECT signal FROM presented_sets WHERE id = x.set_id),"
        " (SELECT modality FROM presented_sets WHERE id = x.set_id)",
    ):
        data = {"presented_id": set_id, "ref": ref}
        out.append(Event("try", i, n, t, Signal(s), Modality(m), data))
    for i, n, t, s, m, opts, choice in rows(
        "query_answers", "x.signal, x.modality, x.options, x.choice"
    ):
        data = {"options": json.loads(opts), "choice": choice}
        out.append(Event("query_answer", i, n, t, Signal(s), Modality(m), data))
    for i, n, t, s, m, trial in rows("rankings", "x.signal, x.modality, x.trial"):
        out.append(Event("ranking", i, n, t, Signal(s), Modality(m), {"trial": trial}))
    for i, n, t, s, m, ref in rows("finalizations", "x.signal, x.modality, x.ref"):
        out.append(Event("finalize", i, n, t, Signal(s), Modality(m), {"ref": ref}))
    order = {
        k: j
        for j, k in enumerate(("search", "presented", "try", "query_answer", "ranking", "finalize"))
    }
    out.sort(key=lambda e: (e.time, order[e.kind], e.id))
    return out


def counts(conn: sqlite3.Connection, uid: int | None) -> dict[str, int]:
    """Rows per user table."""
    out = {}
    for table in USER_TABLES:
        where, args = _where(uid)
        (n,) = conn.execute(f"SELECT COUNT(*) FROM {table}{where}", args).fetchone()
        out[table] = int(n)
    return out


class StoreReads:
    """The read methods of :class:`~kuri_customizer.store.Store` (a mixin)."""

    def _conn(self) -> sqlite3.Connection:  # pragma: no cover - provided by Store
        raise NotImplementedError

    def user(self, name: Any, *, create: bool = True) -> User:  # pragma: no cover
        raise NotImplementedError

    # -- reads ---------------------------------------------------------------------------

    def _filter_uid(self, user: UserLike | None) -> int | None:
        """The user's id for a filter; an unknown user matches nothing (id -1)."""
        if user is None:
            return None
        try:
            return self.user(user, create=False).id
        except NotFoundError:
            return -1

    def final_signals(self, user: UserLike) -> dict[Signal, dict[Modality, BehaviorRef | None]]:
        """The current (latest) choice per signal and modality; unset pairs are absent
        ({} for an unknown user)."""
        uid = self._filter_uid(user)
        return {} if uid is None else final_signals(self._conn(), uid)

    def finalizations(
        self, *, user: UserLike | None = None, signal: str | Signal | None = None
    ) -> list[Finalization]:
        """Every finalization (history), oldest first."""
        return finalizations(
            self._conn(), self._filter_uid(user), None if signal is None else parse_signal(signal)
        )

    def presented_sets(
        self,
        *,
        user: UserLike | None = None,
        signal: str | Signal | None = None,
        modality: str | Modality | None = None,
        context: str | None = None,
    ) -> list[PresentedSet]:
        """Presented sets with their explored / ignored split, oldest first."""
        return presented_sets(
            self._conn(),
            uid=self._filter_uid(user),
            signal=None if signal is None else parse_signal(signal),
            modality=None if modality is None else parse_modality(modality),
            context=context,
        )

    def query_answers(
        self,
        *,
        user: UserLike | None = None,
        signal: str | Signal | None = None,
        modality: str | Modality | None = None,
    ) -> list[QueryAnswer]:
        """Quick-choice answers, oldest first."""
        return query_answers(
            self._conn(),
            uid=self._filter_uid(user),
            signal=None if signal is None else parse_signal(signal),
            modality=None if modality is None else parse_modality(modality),
        )

    def rankings(
        self,
        *,
        user: UserLike | None = None,
        signal: str | Signal | None = None,
        modality: str | Modality | None = None,
    ) -> list[Ranking]:
        """Rankings, oldest first."""
        return rankings(
            self._conn(),
            uid=self._filter_uid(user),
            signal=None if signal is None else parse_signal(signal),
            modality=None if modality is None else parse_modality(modality),
        )

    def events(self, *, user: UserLike | None = None, since: float | None = None) -> list[Event]:
        """Every event (searches, sets, tries, answers, rankings, finalizations) in time order."""
        return events(self._conn(), uid=self._filter_uid(user), since=since)

    def counts(self, user: UserLike | None = None) -> dict[str, int]:
        """Rows per event table (all users, or one)."""
        return counts(self._conn(), self._filter_uid(user))
