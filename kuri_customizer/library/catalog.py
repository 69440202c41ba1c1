"""The behavior catalog: records, search, data loading and thumbnails over one SQLite file.

from kuri_customizer.library import open_library
lib = open_library(data_dir)                 # builds/updates the builtin catalog
lib.search("look left", modality="kinetic", tags=("blink",), limit=20)
lib.load("kinetic:1337").trajectory          # (50, 3) radians
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import threading
from collections import OrderedDict
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from kuri_customizer import paths
from kuri_customizer.errors import NotFoundError, ValidationError
from kuri_customizer.library import db, search, thumbnails
from kuri_customizer.library.builtin.sources import make_source
from kuri_customizer.library.records import (
    AuditoryData,
    Behavior,
    BehaviorData,
    KineticData,
    VisualData,
)
from kuri_customizer.names import BUILTIN, MODALITIES, BehaviorRef, Modality, parse_modality

ProgressCallback = Callable[[str, int, int], None]
"""``callback(stage, done, total)``: stage is e.g. ``"kinetic records"``, ``"visual thumbnails"``."""

MAX_LIMIT = 100
RANK_CAP = 2000
"""An unselective query ranks only this many of its matches (see ``Library._ranked``)."""
_COLUMNS = "rowid, collection, modality, id, name, tags, description, source, recipe, duration_s"


class Library:
    """The catalog of one data directory (thread-safe; one SQLite connection)."""

    def __init__(self, data_dir: Path, *, cache_size: int = 32) -> None:
        """Open (and create the tables of) the catalog in ``data_dir``; builds nothing.

        Args:
            data_dir: the user data directory.
            cache_size: how many loaded behaviors to keep in memory.
        """
        self.data_dir = paths.data_dir(data_dir)
        self.db_path = paths.database_path(self.data_dir)
        self._conn = db.connect(self.db_path)
        self._lock = threading.RLock()
        self._sources: dict[Modality, Any] = {}
        self._cache: OrderedDict[tuple[BehaviorRef, str], BehaviorData] = OrderedDict()
        self._cache_size = cache_size

    # ---- plumbing ---------------------------------------------------------------------
    def close(self) -> None:
        """Close the database connection."""
        with self._lock:
            self._conn.close()

    def __enter__(self) -> Library:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def execute(self, sql: str, params: Sequence[Any] = ()) -> list[tuple]:
        """Run one read query under the lock (for the build and import modules)."""
        with self._lock:
            return self._conn.execute(sql, params).fetchall()

    def transaction(self) -> _Transaction:
        """``with lib.transaction() as conn:`` — one ``BEGIN IMMEDIATE`` ... ``COMMIT``."""
        return _Transaction(self)

    def source(self, modality: Modality | str) -> Any:
        """The builtin source object of ``modality`` (created once)."""
        m = parse_modality(modality)
        with self._lock:
            if m not in self._sources:
                self._sources[m] = make_source(m)
            return self._sources[m]

    def set_source(self, source: Any) -> None:
        """Use ``source`` for its modality (tests and custom builds)."""
        with self._lock:
            self._sources[source.modality] = source

    # ---- records ----------------------------------------------------------------------
    def get(self, ref: BehaviorRef | str) -> Behavior:
        """The record of ``ref``.

        Raises:
            NotFoundError: for a reference that is not in the library.
        """
        r = BehaviorRef.parse(ref)
        rows = self.execute(
            f"SELECT {_COLUMNS} FROM lib_behaviors WHERE collection=? AND modality=? AND id=?",
            (r.collection, r.modality.value, r.id),
        )
        if not rows:
            raise NotFoundError(
                f"behavior {r}: not in the library (see `kuri-customizer library search`)"
            )
        return _behavior(rows[0])

    def get_many(self, refs: Iterable[BehaviorRef | str]) -> list[Behavior]:
        """Records of ``refs`` in the given order (NotFoundError for any unknown one)."""
        return [self.get(r) for r in refs]

    def refs(self, modality: Modality | str, *, collection: str | None = None) -> list[BehaviorRef]:
        """Every behavior of ``modality`` (builtin first, then collections by name), id order."""
        m = parse_modality(modality)
        sql = "SELECT collection, id FROM lib_behaviors WHERE modality=?"
        params: list[Any] = [m.value]
        if collection is not None:
            sql += " AND collection=?"
            params.append(collection)
        sql += " ORDER BY coll_order, collection, id"
        return [BehaviorRef(c, m, int(i)) for c, i in self.execute(sql, params)]

    def count(
        self, modality: Modality | str | None = None, *, collection: str | None = None
    ) -> int:
        """Number of behaviors (of one modality and/or collection)."""
        sql, params = "SELECT COUNT(*) FROM lib_behaviors WHERE 1=1", []
        if modality is not None:
            sql += " AND modality=?"
            params.append(parse_modality(modality).value)
        if collection is not None:
            sql += " AND collection=?"
            params.append(collection)
        return int(self.execute(sql, params)[0][0])

    def collections(self) -> list[dict[str, Any]]:
        """One dict per (collection, modality): version, count, complete flags, origin."""
        rows = self.execute(
            "SELECT collection, modality, version, count, complete, thumbs_complete, origin "
            "FROM lib_sources ORDER BY collection <> 'builtin', collection, modality"
        )
        return [
            {
                "collection": c,
                "modality": m,
                "version": v,
                "count": int(n),
                "complete": bool(done),
                "thumbnails_complete": bool(tdone),
                "origin": origin,
            }
            for c, m, v, n, done, tdone, origin in rows
        ]

    def stats(self) -> dict[str, Any]:
        """Counts per modality and per source (collection), plus the library version."""
        per_mod = {m.value: 0 for m in MODALITIES}
        per_source: dict[str, dict[str, int]] = {}
        for c, m, n in self.execute(
            "SELECT collection, modality, COUNT(*) FROM lib_behaviors GROUP BY collection, modality"
        ):
            per_mod[m] = per_mod.get(m, 0) + int(n)
            per_source.setdefault(c, {})[m] = int(n)
        return {
            "total": sum(per_mod.values()),
            "modalities": per_mod,
            "sources": per_source,
            "version": self.version,
            "database": str(self.db_path),
        }

    @property
    def version(self) -> str:
        """Fingerprint of every source's and imported collection's version."""
        rows = self.execute(
            "SELECT collection, modality, version, complete FROM lib_sources ORDER BY collection, modality"
        )
        text = ";".join(f"{c}/{m}={v}:{done}" for c, m, v, done in rows)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def source_version(self, collection: str, modality: Modality | str) -> str | None:
        """Stored version of one (collection, modality), None when never built."""
        rows = self.execute(
            "SELECT version FROM lib_sources WHERE collection=? AND modality=? AND complete=1",
            (collection, parse_modality(modality).value),
        )
        return rows[0][0] if rows else None

    def all_tags(
        self, modality: Modality | str, *, collection: str | None = None
    ) -> list[tuple[str, int]]:
        """(tag, count) of ``modality``, most frequent first, then alphabetical."""
        m = parse_modality(modality)
        if collection is None:
            rows = self.execute(
                "SELECT tag, COUNT(*) AS n FROM lib_tags WHERE modality=? GROUP BY tag ORDER BY n DESC, tag",
                (m.value,),
            )
        else:
            rows = self.execute(
                "SELECT t.tag, COUNT(*) AS n FROM lib_tags t JOIN lib_behaviors b ON b.rowid=t.bid "
                "WHERE t.modality=? AND b.collection=? GROUP BY t.tag ORDER BY n DESC, t.tag",
                (m.value, collection),
            )
        return [(t, int(n)) for t, n in rows]

    # ---- search -----------------------------------------------------------------------
    def search(
        self,
        query: str = "",
        *,
        modality: Modality | str | None = None,
        tags: Sequence[str] = (),
        collection: str | None = None,
        limit: int = MAX_LIMIT,
    ) -> list[Behavior]:
        """Ranked full-text search (bm25 over name, tags, description) with filters.

        Every word must match (stemmed, prefix or synonym); when fewer than ``limit`` behaviors
        match them all, behaviors matching some words follow. An empty query lists the
        behaviors in id order (builtin first, then collections by name).

        Args:
            query: free text.
            modality: only this modality.
            tags: only behaviors carrying every one of these tags (exact, lower-case).
            collection: only this collection (``builtin`` for the built-in library).
            limit: at most this many results, 1..100.

        Raises:
            ValidationError: for a limit outside 1..100.
        """
        if not 1 <= int(limit) <= MAX_LIMIT:
            raise ValidationError(f"limit: {limit} is outside 1..{MAX_LIMIT}")
        limit = int(limit)
        where, params = _filters(modality, tags, collection)
        exprs = search.match_expressions(query)
        if not exprs:
            sql = (
                f"SELECT {_prefixed('b')} FROM lib_behaviors b WHERE {where} "
                "ORDER BY b.modality, b.coll_order, b.collection, b.id LIMIT ?"
            )
            return [_behavior(r) for r in self.execute(sql, [*params, limit])]
        keys = _filter_match(modality, tags, collection)
        out: list[Behavior] = []
        seen: set[int] = set()
        for expr in exprs:
            text = f"{{name tags description}} : ({expr})"
            match = f"{keys} AND {text}" if keys else text
            try:
                rows = self._ranked(match, limit + len(seen))
            except sqlite3.OperationalError as exc:  # a query FTS5 cannot parse
                raise ValidationError(f"query: cannot search for {query!r} ({exc})") from exc
            for row in rows:
                if row[0] not in seen and len(out) < limit:
                    seen.add(row[0])
                    out.append(_behavior(row))
            if len(out) >= limit:
                break
        return out

    def _ranked(self, match: str, n: int) -> list[tuple]:
        """Rows of the ``n`` best bm25 matches of ``match``.

        Ranking touches every match, so an unselective query (more than ``RANK_CAP`` matches)
        ranks only its first ``RANK_CAP`` matches in catalog order (builtin first): that bounds
        a search at any library size (p95 ≤ 20 ms at 100,000 behaviors).
        """
        bound = self.execute(
            "SELECT rowid FROM lib_fts WHERE lib_fts MATCH ? ORDER BY rowid LIMIT 1 OFFSET ?",
            (match, RANK_CAP - 1),
        )
        extra, params = ("AND rowid <= ? ", [match, bound[0][0], n]) if bound else ("", [match, n])
        sql = (
            f"SELECT {_prefixed('b')} FROM (SELECT rowid AS r, {db.RANK_FUNCTION.replace('bm25(', 'bm25(lib_fts, ')} "
            f"AS score FROM lib_fts WHERE lib_fts MATCH ? {extra}ORDER BY score LIMIT ?) f "
            "JOIN lib_behaviors b ON b.rowid = f.r "
            "ORDER BY f.score, b.coll_order, b.collection, b.id"
        )
        return self.execute(sql, params)

    # ---- data -------------------------------------------------------------------------
    def load(self, ref: BehaviorRef | str) -> BehaviorData:
        """The data of ``ref``: builtin via its source's ``load(recipe)``, imported from the cache.

        Raises:
            NotFoundError: unknown ref or a missing cached file.
        """
        b = self.get(ref)
        key = (b.ref, json.dumps(b.recipe, sort_keys=True))
        with self._lock:
            if key in self._cache:
                self._cache.move_to_end(key)
                return self._cache[key]
        data = (
            self.source(b.modality).load(b.recipe)
            if b.ref.is_builtin
            else load_imported(self.data_dir, b)
        )
        with self._lock:
            self._cache[key] = data
            while len(self._cache) > self._cache_size:
                self._cache.popitem(last=False)
        return data

    def thumbnail(self, ref: BehaviorRef | str) -> Path:
        """Path of the PNG summary of ``ref`` (rendered and cached on first use)."""
        b = self.get(ref)
        path = thumbnails.thumbnail_path(self.data_dir, b, self._thumb_version(b))
        if not path.is_file():
            if b.ref.is_builtin:
                data = thumbnails.data_for_thumbnail(self.source(b.modality), b.recipe)
            else:
                data = self.load(b.ref)
            thumbnails.write_thumbnail(path, b.modality, data)
        return path

    def _thumb_version(self, b: Behavior) -> str:
        if b.ref.is_builtin:
            return self.source_version(BUILTIN, b.modality) or "unbuilt"
        return str(b.recipe.get("sha", "0"))


class _Transaction:
    def __init__(self, lib: Library) -> None:
        self.lib = lib

    def __enter__(self) -> sqlite3.Connection:
        self.lib._lock.acquire()
        try:
            self.lib._conn.execute("BEGIN IMMEDIATE")
        except BaseException:
            self.lib._lock.release()
            raise
        return self.lib._conn

    def __exit__(self, exc_type: object, *rest: object) -> None:
        try:
            self.lib._conn.execute("COMMIT" if exc_type is None else "ROLLBACK")
        finally:
            self.lib._lock.release()


def _prefixed(alias: str) -> str:
    return ", ".join(f"{alias}.{c.strip()}" for c in _COLUMNS.split(","))


def _filters(
    modality: Modality | str | None, tags: Sequence[str], collection: str | None
) -> tuple[str, list[Any]]:
    clauses, params = ["1=1"], []
    if modality is not None:
        clauses.append("b.modality = ?")
        params.append(parse_modality(modality).value)
    if collection is not None:
        clauses.append("b.collection = ?")
        params.append(collection)
    if isinstance(tags, str):
        tags = (tags,)
    for tag in dict.fromkeys(t.strip().lower() for t in tags if t and t.strip()):
        clauses.append("b.rowid IN (SELECT bid FROM lib_tags WHERE tag = ?)")
        params.append(tag)
    return " AND ".join(clauses), params


def _filter_match(
    modality: Modality | str | None, tags: Sequence[str], collection: str | None
) -> str:
    """FTS5 expression over the ``keys`` column for the filters ("" for none)."""
    parts = [db.modality_key(parse_modality(modality).value)] if modality is not None else []
    if collection is not None:
        parts.append(db.collection_key(collection))
    if isinstance(tags, str):
        tags = (tags,)
    parts += [
        db.tag_key(t) for t in dict.fromkeys(t.strip().lower() for t in tags if t and t.strip())
    ]
    return "{keys} : (" + " AND ".join(parts) + ")" if parts else ""


def _behavior(row: tuple) -> Behavior:
    _rowid, collection, modality, ident, name, tags, description, source, recipe, duration = row
    return Behavior(
        ref=BehaviorRef(collection, Modality(modality), int(ident)),
        name=name,
        tags=tuple(json.loads(tags)),
        description=description,
        source=source,
        recipe=json.loads(recipe),
        duration_s=float(duration),
    )


def load_imported(data_dir: Path, b: Behavior) -> BehaviorData:
    """Read an imported behavior's cached ``.npz`` (written by the importer).

    Raises:
        NotFoundError: when the cached file is gone (re-import the collection).
    """
    rel = b.recipe.get("file")
    path = Path(data_dir) / str(rel)
    if not rel or not path.is_file():
        raise NotFoundError(
            f"behavior {b.ref}: cached data {path} is missing; re-run `library import`"
        )
    with np.load(path, allow_pickle=False) as z:
        if b.modality is Modality.VISUAL:
            return VisualData(frames=z["frames"], fps=float(z["fps"]))
        if b.modality is Modality.AUDITORY:
            return AuditoryData(waveform=z["waveform"], sample_rate=int(z["sample_rate"]))
        times = z["times"] if "times" in z.files and z["times"].size else None
        return KineticData(trajectory=z["trajectory"], rate=float(z["rate"]), times=times)
